# ruff: noqa
# fmt: off
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Telemetry(_message.Message):
    __slots__ = ("uav_id", "mission_id", "step", "time_unix_ms", "x_m", "y_m", "altitude_m", "target_x_m", "target_y_m", "action", "sinr_db", "outage", "reached", "energy_wh", "model_id", "local_fallback", "given_sinr_db", "measured_sinr_db", "measured_outage")
    UAV_ID_FIELD_NUMBER: _ClassVar[int]
    MISSION_ID_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_M_FIELD_NUMBER: _ClassVar[int]
    TARGET_X_M_FIELD_NUMBER: _ClassVar[int]
    TARGET_Y_M_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    SINR_DB_FIELD_NUMBER: _ClassVar[int]
    OUTAGE_FIELD_NUMBER: _ClassVar[int]
    REACHED_FIELD_NUMBER: _ClassVar[int]
    ENERGY_WH_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    LOCAL_FALLBACK_FIELD_NUMBER: _ClassVar[int]
    GIVEN_SINR_DB_FIELD_NUMBER: _ClassVar[int]
    MEASURED_SINR_DB_FIELD_NUMBER: _ClassVar[int]
    MEASURED_OUTAGE_FIELD_NUMBER: _ClassVar[int]
    uav_id: str
    mission_id: str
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
    given_sinr_db: float
    measured_sinr_db: float
    measured_outage: bool
    def __init__(self, uav_id: _Optional[str] = ..., mission_id: _Optional[str] = ..., step: _Optional[int] = ..., time_unix_ms: _Optional[int] = ..., x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., altitude_m: _Optional[float] = ..., target_x_m: _Optional[float] = ..., target_y_m: _Optional[float] = ..., action: _Optional[int] = ..., sinr_db: _Optional[float] = ..., outage: _Optional[float] = ..., reached: _Optional[bool] = ..., energy_wh: _Optional[float] = ..., model_id: _Optional[str] = ..., local_fallback: _Optional[bool] = ..., given_sinr_db: _Optional[float] = ..., measured_sinr_db: _Optional[float] = ..., measured_outage: _Optional[bool] = ...) -> None: ...

class TelemetryBatch(_message.Message):
    __slots__ = ("samples",)
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    samples: _containers.RepeatedCompositeFieldContainer[Telemetry]
    def __init__(self, samples: _Optional[_Iterable[_Union[Telemetry, _Mapping]]] = ...) -> None: ...
