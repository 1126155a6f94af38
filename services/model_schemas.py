"""The REST schemas of a stored model that the SDL and the rApp both answer with: a summary
(no weights) and its detail with configuration, metrics and lineage."""

from __future__ import annotations

from typing import Any, Self

from pydantic import BaseModel, ConfigDict, Field

from uavoran.wire.messages import ModelArtifact


class ModelSummary(BaseModel):
    """A stored model without its weights (from an SDL row or a metadata-only artifact)."""

    model_config = ConfigDict(from_attributes=True)

    id: str
    scenario: str
    parent_id: str | None
    sha256: str
    size_bytes: int
    created_unix_ms: int
    stored_unix_ms: int | None = Field(
        None, description="when the SDL stored it (the SDL's answers; null in the rApp's)"
    )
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
            stored_unix_ms=None,
            withheld=artifact.withheld,
        )


class ModelDetail(ModelSummary):
    """A model with its configuration, metrics and lineage (itself first, the root last)."""

    config: dict[str, Any]
    metrics: dict[str, Any]
    lineage: list[ModelSummary]
