# ruff: noqa
# fmt: off
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class ActionRequest(_message.Message):
    __slots__ = ("uav_id", "scenario", "model_id", "observation", "deadline_ms")
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    uav_id: str
    scenario: str
    model_id: str
    observation: _containers.RepeatedScalarFieldContainer[float]
    deadline_ms: int
    def __init__(self, uav_id: _Optional[str] = ..., scenario: _Optional[str] = ..., model_id: _Optional[str] = ..., observation: _Optional[_Iterable[float]] = ..., deadline_ms: _Optional[int] = ...) -> None: ...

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
