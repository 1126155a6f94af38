"""``GET /health``: the service is up and its database answers; the stored mission results
that reached their target and that did not; the telemetry counters, gaps included."""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated

from fastapi import APIRouter, Depends, Request
from sqlalchemy import func, select, text

from services.shared_data_layer.api.deps import SessionDep
from services.shared_data_layer.api.schemas import Health
from services.shared_data_layer.storage.tables import MissionResultRow
from services.shared_data_layer.storage.telemetry import TelemetryStats

router = APIRouter(tags=["health"])


def _telemetry_stats(request: Request) -> TelemetryStats | None:
    """The telemetry writer's counters the app was made with (None: none)."""
    return getattr(request.app.state, "telemetry", None)


TelemetryDep = Annotated[TelemetryStats | None, Depends(_telemetry_stats)]


@router.get("/health")
def health(session: SessionDep, stats: TelemetryDep = None) -> Health:
    """``ok``, the database dialect, the schema revision it is at, the mission results
    stored, reached and not, and the telemetry counters (a gap no cache could fill is
    ``missing_steps`` / ``zenoh_missed``, never silent)."""
    revision = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    counts = dict(
        session.execute(
            select(MissionResultRow.reached, func.count()).group_by(MissionResultRow.reached)
        ).all()
    )
    return Health(
        status="ok",
        database=session.get_bind().dialect.name,
        schema_revision=revision,
        mission_results={
            "reached": counts.get(True, 0),
            "not_reached": counts.get(False, 0),
        },
        telemetry=None if stats is None else asdict(stats),
    )
