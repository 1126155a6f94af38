"""``/v1/trainings``: stored training runs."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from services.shared_data_layer.api.deps import Id, SessionDep
from services.shared_data_layer.api.schemas import TrainingRun
from services.shared_data_layer.storage import reads

router = APIRouter(prefix="/v1/trainings", tags=["trainings"])


@router.get("/{run_id}")
def get_training(session: SessionDep, run_id: Id) -> TrainingRun:
    """One training run: curve, energy and method, Table I metrics."""
    row = reads.training_run(session, run_id)
    if row is None:
        raise HTTPException(status_code=404, detail=f"training run {run_id!r} is not stored")
    return TrainingRun.model_validate(row)
