# ruff: noqa
# fmt: off
from uavoran.wire import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Mission(_message.Message):
    __slots__ = ("mission_id", "uav_id", "scenario", "users", "target_area", "target", "start", "base_model_id", "finetune_episodes", "created_unix_ms", "tolerance_m", "map_error_db", "map_error_corr_m", "map_error_seed", "map_version")
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    USERS_FIELD_NUMBER: _ClassVar[int]
    TARGET_AREA_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    BASE_MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    FINETUNE_EPISODES_FIELD_NUMBER: _ClassVar[int]
    CREATED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    TOLERANCE_M_FIELD_NUMBER: _ClassVar[int]
    MAP_ERROR_DB_FIELD_NUMBER: _ClassVar[int]
    MAP_ERROR_CORR_M_FIELD_NUMBER: _ClassVar[int]
    MAP_ERROR_SEED_FIELD_NUMBER: _ClassVar[int]
    MAP_VERSION_FIELD_NUMBER: _ClassVar[int]
    mission_id: str
    uav_id: str
    scenario: str
    users: _containers.RepeatedCompositeFieldContainer[_common_pb2.Point2]
    target_area: _common_pb2.Area
    target: _common_pb2.Point2
    start: _common_pb2.Point2
    base_model_id: str
    finetune_episodes: int
    created_unix_ms: int
    tolerance_m: float
    map_error_db: float
    map_error_corr_m: float
    map_error_seed: int
    map_version: int
    def __init__(self, mission_id: _Optional[str] = ..., uav_id: _Optional[str] = ..., scenario: _Optional[str] = ..., users: _Optional[_Iterable[_Union[_common_pb2.Point2, _Mapping]]] = ..., target_area: _Optional[_Union[_common_pb2.Area, _Mapping]] = ..., target: _Optional[_Union[_common_pb2.Point2, _Mapping]] = ..., start: _Optional[_Union[_common_pb2.Point2, _Mapping]] = ..., base_model_id: _Optional[str] = ..., finetune_episodes: _Optional[int] = ..., created_unix_ms: _Optional[int] = ..., tolerance_m: _Optional[float] = ..., map_error_db: _Optional[float] = ..., map_error_corr_m: _Optional[float] = ..., map_error_seed: _Optional[int] = ..., map_version: _Optional[int] = ...) -> None: ...

class MissionResult(_message.Message):
    __slots__ = ("mission_id", "uav_id", "scenario", "model_id", "training_run_id", "reached", "steps", "outage_events", "cost", "optimal_cost", "trajectory", "energy_wh", "xapp_actions", "local_fallback_actions", "started_unix_ms", "finished_unix_ms", "finetuned_model_id", "finetune_promoted", "gate_detail", "map_version")
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    TRAINING_RUN_ID_FIELD_NUMBER: _ClassVar[int]
    REACHED_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    OUTAGE_EVENTS_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    OPTIMAL_COST_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_FIELD_NUMBER: _ClassVar[int]
    XAPP_ACTIONS_FIELD_NUMBER: _ClassVar[int]
    LOCAL_FALLBACK_ACTIONS_FIELD_NUMBER: _ClassVar[int]
    STARTED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    FINISHED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    FINETUNED_MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    FINETUNE_PROMOTED_FIELD_NUMBER: _ClassVar[int]
    GATE_DETAIL_FIELD_NUMBER: _ClassVar[int]
    MAP_VERSION_FIELD_NUMBER: _ClassVar[int]
    mission_id: str
    uav_id: str
    scenario: str
    model_id: str
    training_run_id: str
    reached: bool
    steps: int
    outage_events: float
    cost: float
    optimal_cost: float
    trajectory: _containers.RepeatedCompositeFieldContainer[_common_pb2.Point2]
    energy_wh: float
    xapp_actions: int
    local_fallback_actions: int
    started_unix_ms: int
    finished_unix_ms: int
    finetuned_model_id: str
    finetune_promoted: bool
    gate_detail: str
    map_version: int
    def __init__(self, mission_id: _Optional[str] = ..., uav_id: _Optional[str] = ..., scenario: _Optional[str] = ..., model_id: _Optional[str] = ..., training_run_id: _Optional[str] = ..., reached: _Optional[bool] = ..., steps: _Optional[int] = ..., outage_events: _Optional[float] = ..., cost: _Optional[float] = ..., optimal_cost: _Optional[float] = ..., trajectory: _Optional[_Iterable[_Union[_common_pb2.Point2, _Mapping]]] = ..., energy_wh: _Optional[float] = ..., xapp_actions: _Optional[int] = ..., local_fallback_actions: _Optional[int] = ..., started_unix_ms: _Optional[int] = ..., finished_unix_ms: _Optional[int] = ..., finetuned_model_id: _Optional[str] = ..., finetune_promoted: _Optional[bool] = ..., gate_detail: _Optional[str] = ..., map_version: _Optional[int] = ...) -> None: ...

class MissionStatus(_message.Message):
    __slots__ = ("mission_id", "uav_id", "phase", "episodes_done", "episodes_budget", "model_id", "step", "detail", "time_unix_ms")
    class Phase(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
        __slots__ = ()
        PHASE_UNSPECIFIED: _ClassVar[MissionStatus.Phase]
        PHASE_ACCEPTED: _ClassVar[MissionStatus.Phase]
        PHASE_DOWNLOADING: _ClassVar[MissionStatus.Phase]
        PHASE_FINETUNING: _ClassVar[MissionStatus.Phase]
        PHASE_UPLOADING: _ClassVar[MissionStatus.Phase]
        PHASE_FLYING: _ClassVar[MissionStatus.Phase]
        PHASE_COMPLETED: _ClassVar[MissionStatus.Phase]
        PHASE_FAILED: _ClassVar[MissionStatus.Phase]
        PHASE_NOT_REACHED: _ClassVar[MissionStatus.Phase]
    PHASE_UNSPECIFIED: MissionStatus.Phase
    PHASE_ACCEPTED: MissionStatus.Phase
    PHASE_DOWNLOADING: MissionStatus.Phase
    PHASE_FINETUNING: MissionStatus.Phase
    PHASE_UPLOADING: MissionStatus.Phase
    PHASE_FLYING: MissionStatus.Phase
    PHASE_COMPLETED: MissionStatus.Phase
    PHASE_FAILED: MissionStatus.Phase
    PHASE_NOT_REACHED: MissionStatus.Phase
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    PHASE_FIELD_NUMBER: _ClassVar[int]
    EPISODES_DONE_FIELD_NUMBER: _ClassVar[int]
    EPISODES_BUDGET_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    DETAIL_FIELD_NUMBER: _ClassVar[int]
    TIME_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    mission_id: str
    uav_id: str
    phase: MissionStatus.Phase
    episodes_done: int
    episodes_budget: int
    model_id: str
    step: int
    detail: str
    time_unix_ms: int
    def __init__(self, mission_id: _Optional[str] = ..., uav_id: _Optional[str] = ..., phase: _Optional[_Union[MissionStatus.Phase, str]] = ..., episodes_done: _Optional[int] = ..., episodes_budget: _Optional[int] = ..., model_id: _Optional[str] = ..., step: _Optional[int] = ..., detail: _Optional[str] = ..., time_unix_ms: _Optional[int] = ...) -> None: ...

class MissionCancel(_message.Message):
    __slots__ = ("mission_id", "uav_id", "reason", "time_unix_ms")
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    TIME_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    mission_id: str
    uav_id: str
    reason: str
    time_unix_ms: int
    def __init__(self, mission_id: _Optional[str] = ..., uav_id: _Optional[str] = ..., reason: _Optional[str] = ..., time_unix_ms: _Optional[int] = ...) -> None: ...
