"""Schemas of ``/v1/models``: registered models, their metadata and lineage, and a
fine-tune beside its from-scratch reference."""

from __future__ import annotations

from typing import Any, Self

from pydantic import BaseModel, Field

from uavoran.wire.messages import ModelArtifact


class ModelSummary(BaseModel):
    """A registered model without its weights."""

    id: str
    scenario: str
    parent_id: str | None
    sha256: str
    size_bytes: int
    created_unix_ms: int
    withheld: bool = Field(
        False,
        description="stored, never served as the latest of its scenario: a mission's "
        "fine-tune that failed its promotion gate (metrics.gate says why)",
    )

    @classmethod
    def of(cls, artifact: ModelArtifact) -> Self:
        """The summary of a (metadata-only) artifact."""
        return cls(
            id=artifact.model_id,
            scenario=artifact.scenario,
            parent_id=artifact.parent_model_id or None,
            sha256=artifact.sha256,
            size_bytes=artifact.size_bytes,
            created_unix_ms=artifact.created_unix_ms,
            withheld=artifact.withheld,
        )


class ModelDetail(ModelSummary):
    """A model with its configuration, metrics and lineage (itself first, the root last)."""

    config: dict[str, Any]
    metrics: dict[str, Any]
    lineage: list[ModelSummary]


class ModelList(BaseModel):
    """``GET /v1/models``: newest first."""

    models: list[ModelSummary]


class FinetuneFigures(BaseModel):
    """What a fine-tune spent and the quality it reached (its model's metrics)."""

    model_id: str
    scenario: str
    episodes: int | None
    train_time_s: float | None
    energy_wh: float | None
    energy_method: str | None
    energy_measured: bool | None = None
    success_rate: float | None
    optimality_gap: float | None = Field(description="on the evaluation set; null: unknown")


class ScratchReference(BaseModel):
    """From-scratch runs in the fine-tune's city to the gap it reached (success >= 95 %):
    Kaplan-Meier medians over their seeds (null where under half of them got there)."""

    city: str
    gap: float
    success_threshold: float
    n: int = Field(description="seeds")
    reached: int = Field(description="seeds that got to the gap within their budget")
    episodes: int | None
    train_time_s: float | None
    energy_wh: float | None
    seeds: list[int]
    budget_episodes: list[int]
    commands: list[str] = Field(description="what measured the runs")
    energy_methods: list[str]
    energy_measured: bool = Field(description="every run's energy measured, not estimated")
    label: str


class FigureRatios(BaseModel):
    """Fine-tune / from-scratch reference (null where a median is missing or zero)."""

    episodes: float | None
    train_time_s: float | None
    energy_wh: float | None


class ScratchComparison(BaseModel):
    """``GET /v1/models/{id}/scratch-reference``: a fine-tune beside from-scratch training in
    its own city at the quality it reached (the shipped reference, never its parent's
    training elsewhere); ``note`` and ``reason`` where there is no such reference."""

    finetune: FinetuneFigures
    reference: ScratchReference | None
    ratio: FigureRatios | None
    label: str | None
    note: str | None
    reason: str | None
