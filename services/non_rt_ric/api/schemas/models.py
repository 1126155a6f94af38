"""Schemas of ``/v1/models``: registered models, their metadata and lineage."""

from __future__ import annotations

from typing import Any, Self

from pydantic import BaseModel

from uavoran.wire.messages import ModelArtifact


class ModelSummary(BaseModel):
    """A registered model without its weights."""

    id: str
    scenario: str
    parent_id: str | None
    sha256: str
    size_bytes: int
    created_unix_ms: int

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
        )


class ModelDetail(ModelSummary):
    """A model with its configuration, metrics and lineage (itself first, the root last)."""

    config: dict[str, Any]
    metrics: dict[str, Any]
    lineage: list[ModelSummary]


class ModelList(BaseModel):
    """``GET /v1/models``: newest first."""

    models: list[ModelSummary]
