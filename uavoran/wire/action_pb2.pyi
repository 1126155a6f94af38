# ruff: noqa
# fmt: off
from uavoran.wire import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class UavState(_message.Message):
    __slots__ = ("position", "target", "last_move", "reach_tolerance_m")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    LAST_MOVE_FIELD_NUMBER: _ClassVar[int]
    REACH_TOLERANCE_M_FIELD_NUMBER: _ClassVar[int]
    position: _common_pb2.Point2
    target: _common_pb2.Point2
    last_move: int
    reach_tolerance_m: float
    def __init__(self, position: _Optional[_Union[_common_pb2.Point2, _Mapping]] = ..., target: _Optional[_Union[_common_pb2.Point2, _Mapping]] = ..., last_move: _Optional[int] = ..., reach_tolerance_m: _Optional[float] = ...) -> None: ...

class ActionRequest(_message.Message):
    __slots__ = ("uav_id", "scenario", "model_id", "observation", "deadline_ms", "state", "map_version")
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    MAP_VERSION_FIELD_NUMBER: _ClassVar[int]
    uav_id: str
    scenario: str
    model_id: str
    observation: _containers.RepeatedScalarFieldContainer[float]
    deadline_ms: int
    state: UavState
    map_version: int
    def __init__(self, uav_id: _Optional[str] = ..., scenario: _Optional[str] = ..., model_id: _Optional[str] = ..., observation: _Optional[_Iterable[float]] = ..., deadline_ms: _Optional[int] = ..., state: _Optional[_Union[UavState, _Mapping]] = ..., map_version: _Optional[int] = ...) -> None: ...

class ActionReply(_message.Message):
    __slots__ = ("action", "model_id", "q_values", "latency_us")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    Q_VALUES_FIELD_NUMBER: _ClassVar[int]
    LATENCY_US_FIELD_NUMBER: _ClassVar[int]
    action: int
    model_id: str
    q_values: _containers.RepeatedScalarFieldContainer[float]
    latency_us: int
    def __init__(self, action: _Optional[int] = ..., model_id: _Optional[str] = ..., q_values: _Optional[_Iterable[float]] = ..., latency_us: _Optional[int] = ...) -> None: ...
