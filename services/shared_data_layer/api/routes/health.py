"""``GET /health``: the service is up and its database answers; the stored mission results
that reached their target and that did not."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import func, select, text

from services.shared_data_layer.api.deps import SessionDep
from services.shared_data_layer.api.schemas import Health
from services.shared_data_layer.storage.tables import MissionResultRow

router = APIRouter(tags=["health"])


@router.get("/health")
def health(session: SessionDep) -> Health:
    """``ok``, the database dialect, the schema revision it is at, and the mission results
    stored, reached and not."""
    revision = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    counts = dict(
        session.execute(
            select(MissionResultRow.reached, func.count()).group_by(MissionResultRow.reached)
        ).all()
    )
    return Health(
        status="ok",
        database=session.bind.dialect.name,
        schema_revision=revision,
        mission_results={
            "reached": counts.get(True, 0),
            "not_reached": counts.get(False, 0),
        },
    )
