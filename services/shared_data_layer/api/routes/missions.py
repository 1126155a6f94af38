"""``/v1/missions``: missions, their results and their telemetry."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query

from services.shared_data_layer.api.deps import MAX_SQL_INT, Id, SessionDep
from services.shared_data_layer.api.schemas import Mission, MissionResult, TelemetryPoint
from services.shared_data_layer.storage import reads

router = APIRouter(prefix="/v1/missions", tags=["missions"])


@router.get("/{mission_id}")
def get_mission(session: SessionDep, mission_id: Id) -> Mission:
    """One mission, with its result once stored."""
    row = reads.mission(session, mission_id)
    if row is None:
        raise HTTPException(status_code=404, detail=f"mission {mission_id!r} is not stored")
    mission = Mission.model_validate(row)
    result = reads.mission_result(session, mission_id)
    if result is not None:
        mission.result = MissionResult.model_validate(result)
    return mission


@router.get("/{mission_id}/telemetry")
def get_telemetry(
    session: SessionDep,
    mission_id: Id,
    uav_id: Id | None = None,
    after_step: Annotated[int, Query(ge=-1, le=MAX_SQL_INT)] = -1,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 10_000,
) -> list[TelemetryPoint]:
    """Telemetry of a mission in step order (steps after ``after_step``, for polling)."""
    if reads.mission(session, mission_id) is None and not reads.has_telemetry(session, mission_id):
        raise HTTPException(
            status_code=404, detail=f"mission {mission_id!r}: no mission and no telemetry stored"
        )
    rows = reads.telemetry(session, mission_id, uav_id=uav_id, after_step=after_step, limit=limit)
    return [TelemetryPoint.model_validate(row) for row in rows]
