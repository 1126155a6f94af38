"""Schemas of ``/v1/models``: registered models, their metadata and lineage, and a
fine-tune beside its from-scratch reference."""

from __future__ import annotations

from pydantic import BaseModel, Field

from services.model_schemas import ModelSummary


class ModelList(BaseModel):
    """``GET /v1/models``: newest first."""

    models: list[ModelSummary]


class FinetuneFigures(BaseModel):
    """What a fine-tune spent and the quality it reached (its model's metrics)."""

    model_id: str
    scenario: str
    episodes: int | None
    train_cpu_s: float | None = Field(description="training CPU seconds, evaluations excluded")
    energy_wh: float | None
    energy_method: str | None
    energy_measured: bool | None = None
    success_rate: float | None
    optimality_gap: float | None = Field(description="on the evaluation set; null: unknown")
    map_error: dict[str, float] = Field(description="the world it flew: db, corr_m, seed")


class ScratchReference(BaseModel):
    """From-scratch runs in the fine-tune's city to the gap it reached (success >= 95 %):
    Kaplan-Meier medians over their seeds (null where under half of them got there)."""

    city: str
    gap: float
    success_threshold: float
    n: int = Field(description="seeds")
    reached: int = Field(description="seeds that got to the gap within their budget")
    episodes: int | None
    train_cpu_s: float | None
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
    train_cpu_s: float | None
    energy_wh: float | None


class ScratchComparison(BaseModel):
    """``GET /v1/models/{id}/scratch-reference``: a fine-tune beside from-scratch training in
    its own city at the quality it reached (the shipped reference, never its parent's
    training elsewhere), on the same map error; ``note`` and ``reason`` where there is no
    such reference."""

    finetune: FinetuneFigures
    reference: ScratchReference | None
    ratio: FigureRatios | None
    label: str | None
    note: str | None
    reason: str | None
