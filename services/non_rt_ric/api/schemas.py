"""Request and response schemas of the REST API (kept apart from the jobs, the missions and
the wire messages they are built from). Request bodies validate everything they can: an
invalid one is answered 422 with the reason."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Self

import numpy as np
from google.protobuf.json_format import MessageToDict
from pydantic import AfterValidator, BaseModel, Field, model_validator

from services.non_rt_ric.bus.missions import MissionPhase, TrackedMission
from services.non_rt_ric.core.scenarios import Within
from services.non_rt_ric.training.jobs import Job, JobStatus, StageResult, TrainingOrder
from uavoran.demand import DemandConfig, DemandResult
from uavoran.env.scenarios import Area, get_scenario
from uavoran.wire import keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Area as AreaMessage
from uavoran.wire.messages import MissionResult, ModelArtifact

MAX_USERS = 10_000
"""Most user positions a request may carry."""
MAX_CHAIN = 16
"""Most scenarios a chain may continue into."""
FINETUNE_EPISODES = 200
"""Default fine-tuning budget of a mission [episodes]."""
MAX_FINETUNE_EPISODES = 5_000
"""Largest fine-tuning budget of a mission [episodes]."""

Finite = Annotated[float, Field(allow_inf_nan=False)]


def _known_scenario(name: str) -> str:
    get_scenario(name)  # a UserError (a ValueError) naming the known scenarios
    return name


def _key_chunk(value: str) -> str:
    try:
        return keys.chunk(value, "id")
    except WireError as exc:
        raise ValueError(str(exc)) from None


ScenarioName = Annotated[
    str, AfterValidator(_known_scenario), Field(description="a scenario (GET /v1/scenarios)")
]
Id = Annotated[
    str,
    Field(min_length=1, max_length=128, description="without / * $ ? # or whitespace"),
    AfterValidator(_key_chunk),
]


# ---------------------------------------------------------------------------- geometry
class Point(BaseModel):
    """A point on the ground [m], in the scenario's map coordinates."""

    x_m: Finite
    y_m: Finite


class AreaBody(BaseModel):
    """An axis-aligned rectangle [m]."""

    x_min_m: Finite
    x_max_m: Finite
    y_min_m: Finite
    y_max_m: Finite

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not (self.x_min_m < self.x_max_m and self.y_min_m < self.y_max_m):
            raise ValueError("an area needs x_min_m < x_max_m and y_min_m < y_max_m")
        return self

    def area(self) -> Area:
        """The library's area."""
        return Area(self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m)

    @classmethod
    def of(cls, area: Area | AreaMessage) -> AreaBody:
        """The body of a library area or an ``Area`` message."""
        return cls(
            x_min_m=area.x_min_m, x_max_m=area.x_max_m, y_min_m=area.y_min_m, y_max_m=area.y_max_m
        )


def _check_inside(scenario: str, points_xy_m: np.ndarray, what: str) -> None:
    """ValueError unless every point ``(N, 2)`` [m] lies in the scenario's map."""
    radio_map = get_scenario(scenario).radio_map()
    inside = radio_map.contains(points_xy_m)
    if not inside.all():
        x0, x1, y0, y1 = radio_map.extent_m
        bad = points_xy_m[~inside][0]
        raise ValueError(
            f"{int((~inside).sum())} {what} outside the {scenario!r} map "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m, e.g. ({bad[0]:g}, {bad[1]:g}) m"
        )


def points_xy_m(points: list[Point]) -> np.ndarray:
    """Points as an ``(N, 2)`` array [m]."""
    return np.array([(p.x_m, p.y_m) for p in points], dtype=float).reshape(-1, 2)


# ---------------------------------------------------------------------------- health
class Health(BaseModel):
    """``GET /health``: 200 when the Zenoh session is open and the SDL answers, else 503."""

    status: Literal["ok", "unavailable"]
    zenoh: Literal["open", "closed"]
    sdl: Literal["reachable", "unreachable"]
    trainings: dict[str, int] = Field(description="training jobs per status")


# ---------------------------------------------------------------------------- scenarios
class ScenarioInfo(BaseModel):
    """A scenario: its map, altitude, O-RU sites, launch and target areas, S_max."""

    name: str
    description: str
    source: Literal["simulated", "raytraced"]
    size_m: list[float] = Field(description="width and height of the map [m]")
    cell_size_m: float
    altitude_m: float = Field(description="UAV altitude of the radio map [m]")
    max_steps: int = Field(description="S_max, the step budget of an episode")
    launch_area: AreaBody
    target_area: AreaBody
    sites_m: list[list[float]] = Field(description="O-RU sites: [x_m, y_m, height_m]")


class ScenarioList(BaseModel):
    """``GET /v1/scenarios``."""

    scenarios: list[ScenarioInfo]


# ---------------------------------------------------------------------------- demand
class DemandOptions(BaseModel):
    """How p* is chosen."""

    sinr_threshold_db: Finite = Field(
        DemandConfig().sinr_threshold_db, ge=-30.0, le=60.0, description="served SINR [dB]"
    )
    within: Within = Field(
        "target-area",
        description="candidate UAV positions: free cells of the scenario's target area (the "
        "environment's episodes, which the UAV fine-tunes on, draw their targets there), or "
        "of the whole map (as `uavoran demand` does by default)",
    )


class DemandRequest(DemandOptions):
    """``POST /v1/demand``."""

    scenario: ScenarioName
    users: list[Point] = Field(min_length=1, max_length=MAX_USERS)

    @model_validator(mode="after")
    def _users_inside(self) -> Self:
        _check_inside(self.scenario, points_xy_m(self.users), "user(s)")
        return self


class Target(BaseModel):
    """The UAV position p* [m]."""

    x_m: float
    y_m: float
    altitude_m: float


class DemandAnswer(BaseModel):
    """p* and the users it serves."""

    target: Target
    served_users: int
    served_fraction: float
    user_sinr_db: list[float] = Field(description="SINR of every user at p* [dB]")

    @classmethod
    def of(cls, result: DemandResult) -> DemandAnswer:
        """The answer of a demand identification."""
        return cls.model_validate(result.to_dict())


# ---------------------------------------------------------------------------- trainings
class TrainingRequest(BaseModel):
    """``POST /v1/trainings``: a training from scratch, a transfer (``base_model_id``), or a
    continual-transfer chain (``chain``: the scenarios to go on to after ``scenario``, each
    warm-started from the model before it; paper Algorithm 1). Budgets left out take the
    service's defaults."""

    scenario: ScenarioName
    base_model_id: Id | None = Field(None, description="registered model to warm-start from")
    seed: int = Field(0, ge=0, le=2**32 - 1)
    max_episodes: int | None = Field(None, ge=1, le=100_000, description="per stage")
    chain: list[ScenarioName] = Field(default_factory=list, max_length=MAX_CHAIN)
    num_envs: int | None = Field(None, ge=1, le=256, description="UAVs collected in parallel")
    eval_episodes: int | None = Field(None, ge=10, le=2_000, description="evaluation set size")
    stop_on_convergence: bool = True

    def order(self) -> TrainingOrder:
        """The job's order."""
        return TrainingOrder(
            stages=(self.scenario, *self.chain),
            base_model_id=self.base_model_id,
            seed=self.seed,
            max_episodes=self.max_episodes,
            num_envs=self.num_envs,
            eval_episodes=self.eval_episodes,
            stop_on_convergence=self.stop_on_convergence,
        )


class TrainingAccepted(BaseModel):
    """A queued job (202): poll ``GET /v1/trainings/{id}``."""

    id: str
    status: JobStatus


class Evaluation(BaseModel):
    """A greedy evaluation during training."""

    episode: int
    train_time_s: float
    energy_wh: float
    success_rate: float
    optimality_gap: float


class Progress(BaseModel):
    """Where the running stage stands."""

    stage: int = Field(description="from 1")
    stages: int
    scenario: str
    episodes: int = Field(description="training episodes done in this stage")
    max_episodes: int = Field(description="the stage's episode budget")
    train_time_s: float
    latest_evaluation: Evaluation | None


class TableI(BaseModel):
    """The paper's Table I figures of a run (None: it never got there)."""

    convergence_episode: int | None = None
    convergence_wall_time_s: float | None = None
    episodes_to_95_success: int | None = None
    energy_wh: float
    energy_wh_per_km2: float
    final_success_rate: float
    optimality_gap: float | None = None


class Stage(BaseModel):
    """A finished stage, stored in the SDL: its model (with parent) and training run."""

    stage: int
    scenario: str
    run_id: str
    model_id: str
    parent_model_id: str | None
    episodes: int
    wall_time_s: float
    energy_wh: float
    energy_method: str
    energy_measured: bool
    metrics: TableI

    @classmethod
    def of(cls, result: StageResult) -> Stage:
        """The view of a stored stage."""
        record = result.record
        metrics = MessageToDict(
            record.metrics,
            preserving_proto_field_name=True,
            always_print_fields_with_no_presence=True,
        )
        return cls(
            stage=result.stage,
            scenario=result.scenario,
            run_id=result.run_id,
            model_id=result.model_id,
            parent_model_id=result.parent_model_id,
            episodes=record.episodes,
            wall_time_s=record.wall_time_s,
            energy_wh=record.energy_wh,
            energy_method=record.energy_method,
            energy_measured=record.energy_measured,
            metrics=TableI.model_validate(metrics),
        )


class Training(BaseModel):
    """A training job: its order, status, progress, and the stages stored so far."""

    id: str
    kind: Literal["train", "transfer", "chain"]
    origin: str = Field(description="request or bootstrap")
    status: JobStatus
    scenario: str
    chain: list[str]
    base_model_id: str | None
    seed: int
    max_episodes: int
    num_envs: int
    eval_episodes: int
    stop_on_convergence: bool
    created_unix_ms: int
    started_unix_ms: int | None
    finished_unix_ms: int | None
    progress: Progress | None
    stages: list[Stage]
    model_id: str | None = Field(description="the last stored stage's model")
    error: str | None

    @classmethod
    def of(cls, job: Job) -> Training:
        """The view of a job."""
        order = job.order
        progress = None
        if job.progress is not None:
            p = job.progress
            progress = Progress(
                stage=p.stage,
                stages=len(order.stages),
                scenario=p.scenario,
                episodes=p.episodes,
                max_episodes=p.max_episodes,
                train_time_s=p.train_time_s,
                latest_evaluation=p.latest_evaluation,
            )
        return cls(
            id=job.id,
            kind=job.kind,
            origin=order.origin,
            status=job.status,
            scenario=order.stages[0],
            chain=list(order.stages[1:]),
            base_model_id=order.base_model_id,
            seed=order.seed,
            max_episodes=order.max_episodes,
            num_envs=order.num_envs,
            eval_episodes=order.eval_episodes,
            stop_on_convergence=order.stop_on_convergence,
            created_unix_ms=job.created_unix_ms,
            started_unix_ms=job.started_unix_ms,
            finished_unix_ms=job.finished_unix_ms,
            progress=progress,
            stages=[Stage.of(s) for s in job.stages],
            model_id=job.stages[-1].model_id if job.stages else None,
            error=job.error,
        )


class TrainingList(BaseModel):
    """``GET /v1/trainings``: newest first."""

    trainings: list[Training]


# ---------------------------------------------------------------------------- models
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


# ---------------------------------------------------------------------------- missions
class MissionRequest(DemandOptions):
    """``POST /v1/missions``: the users (``users``), or the area they are in
    (``target_area``: users drawn in it, seeded by ``seed``), or neither (the scenario's
    target area); p* is identified from them and the mission published to the UAV."""

    uav_id: Id
    scenario: ScenarioName
    users: list[Point] | None = Field(None, min_length=1, max_length=MAX_USERS)
    target_area: AreaBody | None = None
    seed: int = Field(0, ge=0, le=2**32 - 1, description="seeds the users drawn in an area")
    base_model_id: Id | None = Field(None, description="default: the latest `base` model")
    finetune_episodes: int = Field(FINETUNE_EPISODES, ge=0, le=MAX_FINETUNE_EPISODES)

    @model_validator(mode="after")
    def _one_demand(self) -> Self:
        if self.users is not None and self.target_area is not None:
            raise ValueError("give users or target_area, not both")
        if self.users is not None:
            _check_inside(self.scenario, points_xy_m(self.users), "user(s)")
        if self.target_area is not None:
            a = self.target_area
            corners = np.array([[a.x_min_m, a.y_min_m], [a.x_max_m, a.y_max_m]])
            _check_inside(self.scenario, corners, "target_area corner(s)")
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


class MissionOutcome(BaseModel):
    """How the mission went, as the UAV reported it."""

    reached: bool
    steps: int
    outage_events: float
    cost: float
    optimal_cost: float | None
    energy_wh: float
    model_id: str
    training_run_id: str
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
            xapp_actions=result.xapp_actions,
            local_fallback_actions=result.local_fallback_actions,
            started_unix_ms=result.started_unix_ms,
            finished_unix_ms=result.finished_unix_ms,
        )


class Finetune(BaseModel):
    """The UAV's fine-tuning progress."""

    episodes_done: int
    episodes_budget: int


class MissionView(MissionAccepted):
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
            scenario=m.scenario,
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
