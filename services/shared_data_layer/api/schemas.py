"""Response schemas of the REST API (kept apart from the ORM tables)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class _FromRow(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class Health(BaseModel):
    """``GET /health``."""

    status: str
    database: str
    schema_revision: str | None
    mission_results: dict[str, int] = Field(
        description="stored mission results that reached their target and that did not"
    )
    telemetry: dict[str, int] | None = Field(
        default=None,
        description="telemetry since the SDL started: samples received, rows written, "
        "duplicates (received again, stored once), rejected, failed (a write that failed), "
        "missing_steps (steps of a mission never received: past the UAVs' caches) and "
        "zenoh_missed (samples Zenoh's miss detection reported lost for good), uploaded "
        "(samples received in UAV agents' acknowledged batch uploads) and recovered (the rows "
        "those uploads added: steps the live stream lacked, delivered from a UAV's outbox)",
    )


class TrainingRun(_FromRow):
    """A training run: per-episode curve, energy (and its method), Table I metrics."""

    id: str
    scenario: str
    model_id: str | None
    parent_model_id: str | None
    mission_id: str | None
    uav_id: str | None
    episodes: int
    seed: int
    config: dict[str, Any]
    curve: dict[str, list[Any]]
    energy_wh: float
    energy_method: str
    energy_measured: bool
    wall_time_s: float
    metrics: dict[str, Any]
    started_unix_ms: int
    finished_unix_ms: int
    stored_unix_ms: int


class MissionResult(_FromRow):
    """How a mission went."""

    uav_id: str
    model_id: str | None
    training_run_id: str | None
    reached: bool
    steps: int
    outage_events: float
    cost: float
    optimal_cost: float | None
    trajectory_xy_m: list[list[float]]
    energy_wh: float
    xapp_actions: int
    local_fallback_actions: int
    started_unix_ms: int
    finished_unix_ms: int
    finetuned_model_id: str | None = Field(description="the mission's fine-tune, if any")
    finetune_promoted: bool = Field(
        description="the fine-tune passed its promotion gate and flew (else its parent flew)"
    )
    gate_detail: str = Field(description="the gate's verdict and the scores it compared")


class Mission(_FromRow):
    """A mission as sent, with its result once there is one (None while it is not stored)."""

    id: str
    uav_id: str
    scenario: str
    users_xy_m: list[list[float]]
    target_area: dict[str, float] | None
    target_x_m: float | None
    target_y_m: float | None
    start_x_m: float | None
    start_y_m: float | None
    base_model_id: str | None
    finetune_episodes: int
    tolerance_m: float
    created_unix_ms: int
    result: MissionResult | None = None


class TelemetryPoint(_FromRow):
    """One telemetry sample."""

    uav_id: str
    step: int
    time_unix_ms: int
    x_m: float
    y_m: float
    altitude_m: float
    target_x_m: float
    target_y_m: float
    action: int
    sinr_db: float
    outage: float
    reached: bool
    energy_wh: float
    model_id: str
    local_fallback: bool
    given_sinr_db: float | None = Field(description="the map the UAV was given [dB]")
    measured_sinr_db: float | None = Field(
        description="what it measured: one fading draw on the true SINR [dB]"
    )
    measured_outage: bool | None = Field(description="whether it was in outage at that draw")


class MeasuredLayerView(BaseModel):
    """What flights measured in a scenario: per cell measured, in ``cells`` order, the
    samples, the sum of their measured SINRs and the sum of their squares."""

    scenario: str
    shape: list[int] = Field(description="the grid's [ny, nx]")
    cell_size_m: float
    origin_m: list[float] = Field(description="[x0, y0] of the grid's lower-left corner")
    samples: int
    cells: list[int] = Field(description="row-major cell indices (iy * nx + ix), ascending")
    count: list[int]
    sum_db: list[float] = Field(description="sum of the measured SINRs [dB]")
    sum_sq_db2: list[float] = Field(description="sum of their squares [dB^2]")
