"""``/v1/models``: the model registry, read-only (models arrive as Zenoh uploads)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Response

from services.model_schemas import ModelDetail, ModelSummary
from services.runtime import attachment
from services.shared_data_layer.api.deps import MAX_SQL_INT, Id, SessionDep
from services.shared_data_layer.storage import reads
from services.shared_data_layer.storage.tables import ModelRow

router = APIRouter(prefix="/v1/models", tags=["models"])


def _found(row: ModelRow | None, model_id: str) -> ModelRow:
    if row is None:
        raise HTTPException(status_code=404, detail=f"model {model_id!r} is not stored")
    return row


@router.get("")
def list_models(
    session: SessionDep,
    scenario: Id | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=MAX_SQL_INT)] = 0,
) -> list[ModelSummary]:
    """Models newest first (of ``scenario`` if given)."""
    rows = reads.models(session, scenario, limit=limit, offset=offset)
    return [ModelSummary.model_validate(row) for row in rows]


@router.get("/{model_id}")
def get_model(session: SessionDep, model_id: Id) -> ModelDetail:
    """One model with its lineage back to the root."""
    row = _found(reads.model(session, model_id), model_id)
    lineage = [ModelSummary.model_validate(r) for r in reads.lineage(session, row)]
    summary = ModelSummary.model_validate(row).model_dump()
    return ModelDetail(**summary, config=row.config, metrics=row.metrics, lineage=lineage)


@router.get(
    "/{model_id}/weights",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}}},
)
def get_weights(session: SessionDep, model_id: Id) -> Response:
    """The safetensors file of a model (``ETag``: its SHA-256)."""
    row = _found(reads.model(session, model_id, weights=True), model_id)
    return Response(
        content=row.weights,
        media_type="application/octet-stream",
        headers={
            "Content-Disposition": attachment(f"{row.id}.safetensors"),
            "ETag": f'"{row.sha256}"',
        },
    )
