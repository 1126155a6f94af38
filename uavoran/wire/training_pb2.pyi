# ruff: noqa
# fmt: off
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class EpisodeCurve(_message.Message):
    __slots__ = ("returns", "steps", "reached", "outage_events", "epsilon", "energy_wh", "wall_time_s")
    RETURNS_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    REACHED_FIELD_NUMBER: _ClassVar[int]
    OUTAGE_EVENTS_FIELD_NUMBER: _ClassVar[int]
    EPSILON_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    returns: _containers.RepeatedScalarFieldContainer[float]
    steps: _containers.RepeatedScalarFieldContainer[int]
    reached: _containers.RepeatedScalarFieldContainer[bool]
    outage_events: _containers.RepeatedScalarFieldContainer[float]
    epsilon: _containers.RepeatedScalarFieldContainer[float]
    energy_wh: _containers.RepeatedScalarFieldContainer[float]
    wall_time_s: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, returns: _Optional[_Iterable[float]] = ..., steps: _Optional[_Iterable[int]] = ..., reached: _Optional[_Iterable[bool]] = ..., outage_events: _Optional[_Iterable[float]] = ..., epsilon: _Optional[_Iterable[float]] = ..., energy_wh: _Optional[_Iterable[float]] = ..., wall_time_s: _Optional[_Iterable[float]] = ...) -> None: ...

class TableIMetrics(_message.Message):
    __slots__ = ("convergence_episode", "convergence_wall_time_s", "episodes_to_95_success", "energy_wh", "energy_wh_per_km2", "final_success_rate", "optimality_gap")
    CONVERGENCE_EPISODE_FIELD_NUMBER: _ClassVar[int]
    CONVERGENCE_WALL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    EPISODES_TO_95_SUCCESS_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_PER_KM2_FIELD_NUMBER: _ClassVar[int]
    FINAL_SUCCESS_RATE_FIELD_NUMBER: _ClassVar[int]
    OPTIMALITY_GAP_FIELD_NUMBER: _ClassVar[int]
    convergence_episode: int
    convergence_wall_time_s: float
    episodes_to_95_success: int
    energy_wh: float
    energy_wh_per_km2: float
    final_success_rate: float
    optimality_gap: float
    def __init__(self, convergence_episode: _Optional[int] = ..., convergence_wall_time_s: _Optional[float] = ..., episodes_to_95_success: _Optional[int] = ..., energy_wh: _Optional[float] = ..., energy_wh_per_km2: _Optional[float] = ..., final_success_rate: _Optional[float] = ..., optimality_gap: _Optional[float] = ...) -> None: ...

class TrainingRecord(_message.Message):
    __slots__ = ("run_id", "scenario", "model_id", "parent_model_id", "mission_id", "uav_id", "episodes", "seed", "config_json", "curve", "energy_wh", "energy_method", "energy_measured", "wall_time_s", "metrics", "started_unix_ms", "finished_unix_ms")
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    PARENT_MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    CURVE_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_FIELD_NUMBER: _ClassVar[int]
    ENERGY_METHOD_FIELD_NUMBER: _ClassVar[int]
    ENERGY_MEASURED_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_S_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    STARTED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    FINISHED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    run_id: str
    scenario: str
    model_id: str
    parent_model_id: str
    mission_id: str
    uav_id: str
    episodes: int
    seed: int
    config_json: str
    curve: EpisodeCurve
    energy_wh: float
    energy_method: str
    energy_measured: bool
    wall_time_s: float
    metrics: TableIMetrics
    started_unix_ms: int
    finished_unix_ms: int
    def __init__(self, run_id: _Optional[str] = ..., scenario: _Optional[str] = ..., model_id: _Optional[str] = ..., parent_model_id: _Optional[str] = ..., mission_id: _Optional[str] = ..., uav_id: _Optional[str] = ..., episodes: _Optional[int] = ..., seed: _Optional[int] = ..., config_json: _Optional[str] = ..., curve: _Optional[_Union[EpisodeCurve, _Mapping]] = ..., energy_wh: _Optional[float] = ..., energy_method: _Optional[str] = ..., energy_measured: _Optional[bool] = ..., wall_time_s: _Optional[float] = ..., metrics: _Optional[_Union[TableIMetrics, _Mapping]] = ..., started_unix_ms: _Optional[int] = ..., finished_unix_ms: _Optional[int] = ...) -> None: ...
