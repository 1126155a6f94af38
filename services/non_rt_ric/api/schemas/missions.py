"""Schemas of ``/v1/missions``: the request, and the mission as it goes."""

from __future__ import annotations

from typing import Literal, Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.non_rt_ric.api.schemas.common import (
    MAX_USERS,
    AreaBody,
    Finite,
    Id,
    Point,
    ScenarioName,
    Target,
)
from services.non_rt_ric.api.schemas.scenarios import DemandOptions
from services.non_rt_ric.bus.missions import MissionPhase, TrackedMission
from uavoran.wire.messages import MissionResult

FINETUNE_EPISODES = 400
"""Default fine-tuning budget of a mission [episodes]."""
MAX_FINETUNE_EPISODES = 5_000
"""Largest fine-tuning budget of a mission [episodes]."""
DEFAULT_MAP_ERROR_CORR_M = 50.0
"""Decorrelation distance of a mission's map error when the request gives none [m]."""


class MapErrorOptions(BaseModel):
    """The map error a mission flies: the scenario's radio map is the map the UAV is given
    (observations, planners); the true map, which produces the outage the UAV fine-tunes and
    flies in, is it plus a spatially correlated log-normal SINR error
    (:mod:`uavoran.radio.map_error`)."""

    map_error_db: Finite = Field(
        0.0, ge=0.0, description="standard deviation of the SINR error [dB]; 0: none"
    )
    map_error_corr_m: Finite = Field(
        DEFAULT_MAP_ERROR_CORR_M,
        gt=0.0,
        description="decorrelation distance D of the error, autocorrelation exp(-d/D) [m]",
    )
    map_error_seed: int = Field(
        0, ge=0, le=2**32 - 1, description="which error field (the same true map per seed)"
    )


class MissionRequest(MapErrorOptions, DemandOptions):
    """``POST /v1/missions``: the users (``users``), or the area they are in
    (``target_area``: users drawn in it, seeded by ``seed``), or neither (the scenario's
    target area); p* is identified from them and the mission published to the UAV, with the
    map error its fine-tune and flight fly (``map_error_*``, none by default). An unknown key
    is a 422 naming it (a misspelt option would otherwise take its default)."""

    model_config = ConfigDict(extra="forbid")

    uav_id: Id
    scenario: ScenarioName
    users: list[Point] | None = Field(None, min_length=1, max_length=MAX_USERS)
    target_area: AreaBody | None = None
    seed: int = Field(0, ge=0, le=2**32 - 1, description="seeds the users drawn in an area")
    base_model_id: Id | None = Field(None, description="default: the latest `base` model")
    finetune_episodes: int = Field(FINETUNE_EPISODES, ge=0, le=MAX_FINETUNE_EPISODES)
    map: Literal["fused", "prediction"] = Field(
        "fused",
        description="the map the UAV is given: the scenario's map fused with what flights "
        "measured there (a new version when there are new measurements; the prediction "
        "while there are none), or the prediction alone",
    )

    @model_validator(mode="after")
    def _one_demand(self) -> Self:
        if self.users is not None and self.target_area is not None:
            raise ValueError("give users or target_area, not both")
        return self


class MissionAccepted(BaseModel):
    """A published mission (202): poll ``GET /v1/missions/{mission_id}``."""

    mission_id: str
    uav_id: str
    status: MissionPhase
    target: Target
    served_users: int
    served_fraction: float
    base_model_id: str
    map_version: int = Field(
        description="the map the UAV is given: 0, the scenario's (the prediction); N, "
        "version N of its fused map (GET /v1/scenarios/{name}/twin)"
    )


class MissionSent(MissionAccepted):
    """The answer to ``POST /v1/missions`` (202): the mission, and whether its UAV is up."""

    uav_up: bool = Field(description="whether the UAV's agent was up when the mission was sent")
    note: str | None = Field(
        None, description="what to expect when the UAV is not up (the acceptance deadline)"
    )


class MissionOutcome(BaseModel):
    """How the mission went, as the UAV reported it."""

    reached: bool
    steps: int
    outage_events: float
    cost: float
    optimal_cost: float | None
    energy_wh: float
    model_id: str = Field(
        description="the model that flew: the fine-tune if promoted, else its parent"
    )
    training_run_id: str
    finetuned_model_id: str = Field(description="the mission's fine-tune, stored either way")
    finetune_promoted: bool = Field(
        description="the fine-tune passed its promotion gate (it flew and is served as the "
        "latest of its scenario); false: stored withheld, its parent flew"
    )
    gate_detail: str = Field(description="the gate's verdict and the scores it compared")
    xapp_actions: int
    local_fallback_actions: int
    started_unix_ms: int
    finished_unix_ms: int

    @classmethod
    def of(cls, result: MissionResult) -> MissionOutcome:
        """The outcome of a MissionResult."""
        return cls(
            reached=result.reached,
            steps=result.steps,
            outage_events=result.outage_events,
            cost=result.cost,
            optimal_cost=result.optimal_cost if result.HasField("optimal_cost") else None,
            energy_wh=result.energy_wh,
            model_id=result.model_id,
            training_run_id=result.training_run_id,
            finetuned_model_id=result.finetuned_model_id,
            finetune_promoted=result.finetune_promoted,
            gate_detail=result.gate_detail,
            xapp_actions=result.xapp_actions,
            local_fallback_actions=result.local_fallback_actions,
            started_unix_ms=result.started_unix_ms,
            finished_unix_ms=result.finished_unix_ms,
        )


class Finetune(BaseModel):
    """The UAV's fine-tuning progress."""

    episodes_done: int
    episodes_budget: int


class MissionView(MapErrorOptions, MissionAccepted):
    """A mission: as published, where it is, the trajectory so far and the outcome."""

    scenario: str
    detail: str = Field(description="the UAV's note or failure reason")
    users_xy_m: list[list[float]]
    target_area: AreaBody | None
    finetune_episodes: int
    finetune: Finetune | None
    model_id: str | None = Field(description="the model the UAV flies with")
    trajectory_xy_m: list[list[float]] = Field(
        description="the result's trajectory, else the telemetry positions so far"
    )
    result: MissionOutcome | None
    created_unix_ms: int
    updated_unix_ms: int

    @classmethod
    def of(cls, tracked: TrackedMission) -> MissionView:
        """The view of a tracked mission."""
        m = tracked.mission
        area = m.target_area if m.HasField("target_area") else None
        return cls(
            mission_id=m.mission_id,
            uav_id=m.uav_id,
            status=tracked.phase,
            target=Target(x_m=m.target.x_m, y_m=m.target.y_m, altitude_m=tracked.altitude_m),
            served_users=tracked.served_users,
            served_fraction=tracked.served_fraction,
            base_model_id=m.base_model_id,
            map_version=m.map_version,
            scenario=m.scenario,
            map_error_db=m.map_error_db,
            map_error_corr_m=m.map_error_corr_m or DEFAULT_MAP_ERROR_CORR_M,
            map_error_seed=m.map_error_seed,
            detail=tracked.detail,
            users_xy_m=[[u.x_m, u.y_m] for u in m.users],
            target_area=AreaBody.of(area) if area is not None else None,
            finetune_episodes=m.finetune_episodes,
            finetune=(
                Finetune(
                    episodes_done=tracked.episodes_done,
                    episodes_budget=tracked.episodes_budget,
                )
                if tracked.episodes_budget
                else None
            ),
            model_id=tracked.model_id or None,
            trajectory_xy_m=[list(p) for p in tracked.trajectory_xy_m],
            result=MissionOutcome.of(tracked.result) if tracked.result is not None else None,
            created_unix_ms=m.created_unix_ms,
            updated_unix_ms=tracked.updated_unix_ms,
        )


class MissionList(BaseModel):
    """``GET /v1/missions``: newest first."""

    missions: list[MissionView]
