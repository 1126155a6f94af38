"""``/v1/missions``: users or an area -> p* -> a Mission published to the UAV, then followed
from its status, telemetry and result."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response, status

from services.non_rt_ric.api.deps import (
    MissionsDep,
    RegistryDep,
    RequireToken,
    TwinDep,
    UavFeedDep,
)
from services.non_rt_ric.api.schemas.common import Target, points_xy_m
from services.non_rt_ric.api.schemas.missions import (
    MissionList,
    MissionRequest,
    MissionSent,
    MissionView,
)
from services.non_rt_ric.bus.missions import ACCEPT_DEADLINE_S, MissionPhase
from services.non_rt_ric.bus.registry import NotStored, Registry
from services.non_rt_ric.core import scenarios
from services.non_rt_ric.core.missions import plan_mission
from uavoran.model.generalist import NAME as GENERALIST
from uavoran.model.generalist import root_scenarios, shipped_scenario

router = APIRouter(prefix="/v1/missions", tags=["missions"])


def _base_model_id(registry: Registry, requested: str | None) -> str:
    """The requested base model if stored (422 otherwise; ``generalist`` names the latest
    generalist), else the latest root model (see
    :func:`~uavoran.model.generalist.root_scenarios`; 409 while there is
    none)."""
    if requested:
        try:
            if requested == GENERALIST:
                return registry.latest(shipped_scenario()).model_id
            return registry.model(requested).model_id
        except NotStored as exc:
            raise HTTPException(status_code=422, detail=f"base model: {exc}") from None
    for scenario in root_scenarios():
        try:
            return registry.latest(scenario).model_id
        except NotStored:
            continue
    raise HTTPException(
        status_code=409,
        detail="no root model (the generalist or 'base') is registered yet: wait for the "
        "bootstrap (GET /v1/trainings), or train one (POST /v1/trainings "
        '{"scenario": "base"})',
    )


@router.post("", status_code=status.HTTP_202_ACCEPTED, dependencies=RequireToken)
def create_mission(
    body: MissionRequest,
    registry: RegistryDep,
    missions: MissionsDep,
    feed: UavFeedDep,
    twin: TwinDep,
    response: Response,
) -> MissionSent:
    """Identify p*, publish the Mission on ``oran/v1/uav/{uav_id}/mission``; 422 if the
    scenario or the base model is unknown, a user or the area lies outside the map, or a
    map error setting is out of range (``map_error_db`` >= 0, ``map_error_corr_m`` > 0,
    both finite). A mission for a UAV that is not up is sent all the same (an agent that
    starts within the deadline takes it) and says so in ``uav_up`` and ``note``; one that no
    UAV accepts within the deadline fails with that reason. The mission flies the scenario's
    fused map (``map``, :class:`~services.non_rt_ric.bus.twin.TwinMaps`), fused again first
    when there are new measurements, or the prediction; ``map_version`` says which."""
    scenario = scenarios.resolve(body.scenario)
    tracked = plan_mission(
        scenario,
        uav_id=body.uav_id,
        finetune_episodes=body.finetune_episodes,
        users_xy_m=points_xy_m(body.users) if body.users is not None else None,
        area=body.target_area.area() if body.target_area else None,
        seed=body.seed,
        within=body.within,
        sinr_threshold_db=body.sinr_threshold_db,
        map_error_db=body.map_error_db,
        map_error_corr_m=body.map_error_corr_m,
        map_error_seed=body.map_error_seed,
    )
    mission = tracked.mission
    mission.base_model_id = base_model_id = _base_model_id(registry, body.base_model_id)
    mission.map_version = twin.for_mission(scenario) if body.map == "fused" else 0
    missions.publish(tracked)
    uav_up = mission.uav_id in feed.alive(timeout_s=0.5)
    response.headers["Location"] = f"{router.prefix}/{mission.mission_id}"
    return MissionSent(
        mission_id=mission.mission_id,
        uav_id=mission.uav_id,
        status=MissionPhase.PUBLISHED,
        target=Target(
            x_m=mission.target.x_m, y_m=mission.target.y_m, altitude_m=tracked.altitude_m
        ),
        served_users=tracked.served_users,
        served_fraction=tracked.served_fraction,
        base_model_id=base_model_id,
        map_version=mission.map_version,
        uav_up=uav_up,
        note=None
        if uav_up
        else (
            f"{mission.uav_id} is not up now: the mission fails if no agent of that id "
            f"accepts it within {ACCEPT_DEADLINE_S:.0f} s"
        ),
    )


@router.get("")
def list_missions(missions: MissionsDep) -> MissionList:
    """Every mission this rApp published, newest first."""
    return MissionList(missions=[MissionView.of(tracked) for tracked in missions.list()])


@router.get("/{mission_id}")
def get_mission(mission_id: str, missions: MissionsDep) -> MissionView:
    """One mission: status (published, accepted, downloading, finetuning, uploading, flying,
    completed, failed), the trajectory so far, and the result."""
    tracked = missions.get(mission_id)
    if tracked is None:
        raise HTTPException(status_code=404, detail=f"mission {mission_id!r} is unknown")
    return MissionView.of(tracked)


@router.delete(
    "/{mission_id}",
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=RequireToken,
    responses={404: {"description": "unknown"}, 409: {"description": "ended already"}},
)
def cancel_mission(
    mission_id: str, missions: MissionsDep, reason: str = "cancelled by the operator"
) -> MissionView:
    """Call a mission off (``reason``: why, in words): its UAV stops it where it is and it
    ends ``failed`` with the reason; one no UAV has accepted yet is ``failed`` at once. 409
    for a mission that has ended."""
    try:
        tracked = missions.cancel(mission_id, reason[:200])
    except ValueError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    if tracked is None:
        raise HTTPException(status_code=404, detail=f"mission {mission_id!r} is unknown")
    return MissionView.of(tracked)
