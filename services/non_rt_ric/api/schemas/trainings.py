"""Schemas of ``/v1/trainings``: the request, and the job with its progress and stages."""

from __future__ import annotations

from typing import Any, Literal

from google.protobuf.json_format import MessageToDict
from pydantic import BaseModel, ConfigDict, Field

from services.non_rt_ric.api.schemas.common import Id, ScenarioName
from services.non_rt_ric.training.jobs import Job, JobStatus, StageResult, TrainingOrder

MAX_CHAIN = 16
"""Most scenarios a chain may continue into."""


class TrainingRequest(BaseModel):
    """``POST /v1/trainings``: a training from scratch, a transfer (``base_model_id``), or a
    continual-transfer chain (``chain``: the scenarios to go on to after ``scenario``, each
    warm-started from the model before it; paper Algorithm 1). Budgets left out take the
    service's defaults. An unknown key is a 422 naming it."""

    model_config = ConfigDict(extra="forbid")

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


class StageRef(BaseModel):
    """Which stored stage: its index in the chain, scenario, training run and model."""

    stage: int
    scenario: str
    run_id: str
    model_id: str
    parent_model_id: str | None

    @staticmethod
    def fields_of(result: StageResult) -> dict[str, Any]:
        """The reference fields of a stored stage."""
        return {
            "stage": result.stage,
            "scenario": result.scenario,
            "run_id": result.run_id,
            "model_id": result.model_id,
            "parent_model_id": result.parent_model_id,
        }


class Stage(StageRef):
    """A finished stage, stored in the SDL: its model (with parent) and training run."""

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
            **cls.fields_of(result),
            episodes=record.episodes,
            wall_time_s=record.wall_time_s,
            energy_wh=record.energy_wh,
            energy_method=record.energy_method,
            energy_measured=record.energy_measured,
            metrics=TableI.model_validate(metrics),
        )


class StageCurve(StageRef):
    """A stored stage's learning curve: one value per training episode."""

    returns: list[float] = Field(description="undiscounted return")
    steps: list[int]
    reached: list[bool]
    outage_events: list[float] = Field(description="expected outage events")
    epsilon: list[float] = Field(description="exploration rate at the episode's end")
    energy_wh: list[float] = Field(description="cumulative training energy [Wh]")
    wall_time_s: list[float] = Field(description="cumulative training wall time [s]")
    energy_method: str
    energy_measured: bool = Field(description="false: energy_wh is an estimate")

    @classmethod
    def of(cls, result: StageResult) -> StageCurve:
        """The curve of a stored stage's training record."""
        record, curve = result.record, result.record.curve
        return cls(
            **cls.fields_of(result),
            returns=list(curve.returns),
            steps=list(curve.steps),
            reached=list(curve.reached),
            outage_events=list(curve.outage_events),
            epsilon=list(curve.epsilon),
            energy_wh=list(curve.energy_wh),
            wall_time_s=list(curve.wall_time_s),
            energy_method=record.energy_method,
            energy_measured=record.energy_measured,
        )


class TrainingCurves(BaseModel):
    """``GET /v1/trainings/{id}/curves``: the learning curve of each stored stage."""

    id: str
    status: JobStatus
    stages: list[StageCurve]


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
                latest_evaluation=(
                    None
                    if p.latest_evaluation is None
                    else Evaluation.model_validate(p.latest_evaluation)
                ),
            )
        # a job's order is resolved when it is submitted: every budget is set
        assert order.max_episodes is not None
        assert order.num_envs is not None and order.eval_episodes is not None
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
