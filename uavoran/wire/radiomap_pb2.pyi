# ruff: noqa
# fmt: off
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Float32Grid(_message.Message):
    __slots__ = ("ny", "nx", "data")
    NY_FIELD_NUMBER: _ClassVar[int]
    NX_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    ny: int
    nx: int
    data: bytes
    def __init__(self, ny: _Optional[int] = ..., nx: _Optional[int] = ..., data: _Optional[bytes] = ...) -> None: ...

class RadioMap(_message.Message):
    __slots__ = ("name", "cell_size_m", "origin_x_m", "origin_y_m", "altitude_m", "sinr_db", "outage", "building_height_m", "meta_json")
    NAME_FIELD_NUMBER: _ClassVar[int]
    CELL_SIZE_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_X_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_Y_M_FIELD_NUMBER: _ClassVar[int]
    ALTITUDE_M_FIELD_NUMBER: _ClassVar[int]
    SINR_DB_FIELD_NUMBER: _ClassVar[int]
    OUTAGE_FIELD_NUMBER: _ClassVar[int]
    BUILDING_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    META_JSON_FIELD_NUMBER: _ClassVar[int]
    name: str
    cell_size_m: float
    origin_x_m: float
    origin_y_m: float
    altitude_m: float
    sinr_db: Float32Grid
    outage: Float32Grid
    building_height_m: Float32Grid
    meta_json: str
    def __init__(self, name: _Optional[str] = ..., cell_size_m: _Optional[float] = ..., origin_x_m: _Optional[float] = ..., origin_y_m: _Optional[float] = ..., altitude_m: _Optional[float] = ..., sinr_db: _Optional[_Union[Float32Grid, _Mapping]] = ..., outage: _Optional[_Union[Float32Grid, _Mapping]] = ..., building_height_m: _Optional[_Union[Float32Grid, _Mapping]] = ..., meta_json: _Optional[str] = ...) -> None: ...

class MeasuredLayer(_message.Message):
    __slots__ = ("scenario", "ny", "nx", "cell_size_m", "origin_x_m", "origin_y_m", "cells", "count", "sum_db", "sum_sq_db2", "samples")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    NY_FIELD_NUMBER: _ClassVar[int]
    NX_FIELD_NUMBER: _ClassVar[int]
    CELL_SIZE_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_X_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_Y_M_FIELD_NUMBER: _ClassVar[int]
    CELLS_FIELD_NUMBER: _ClassVar[int]
    COUNT_FIELD_NUMBER: _ClassVar[int]
    SUM_DB_FIELD_NUMBER: _ClassVar[int]
    SUM_SQ_DB2_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    scenario: str
    ny: int
    nx: int
    cell_size_m: float
    origin_x_m: float
    origin_y_m: float
    cells: _containers.RepeatedScalarFieldContainer[int]
    count: _containers.RepeatedScalarFieldContainer[int]
    sum_db: _containers.RepeatedScalarFieldContainer[float]
    sum_sq_db2: _containers.RepeatedScalarFieldContainer[float]
    samples: int
    def __init__(self, scenario: _Optional[str] = ..., ny: _Optional[int] = ..., nx: _Optional[int] = ..., cell_size_m: _Optional[float] = ..., origin_x_m: _Optional[float] = ..., origin_y_m: _Optional[float] = ..., cells: _Optional[_Iterable[int]] = ..., count: _Optional[_Iterable[int]] = ..., sum_db: _Optional[_Iterable[float]] = ..., sum_sq_db2: _Optional[_Iterable[float]] = ..., samples: _Optional[int] = ...) -> None: ...

class FusedMap(_message.Message):
    __slots__ = ("scenario", "version", "radio_map", "std_db", "samples", "cells_observed", "prior_db", "prior_corr_m", "created_unix_ms")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    RADIO_MAP_FIELD_NUMBER: _ClassVar[int]
    STD_DB_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    CELLS_OBSERVED_FIELD_NUMBER: _ClassVar[int]
    PRIOR_DB_FIELD_NUMBER: _ClassVar[int]
    PRIOR_CORR_M_FIELD_NUMBER: _ClassVar[int]
    CREATED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    scenario: str
    version: int
    radio_map: RadioMap
    std_db: Float32Grid
    samples: int
    cells_observed: int
    prior_db: float
    prior_corr_m: float
    created_unix_ms: int
    def __init__(self, scenario: _Optional[str] = ..., version: _Optional[int] = ..., radio_map: _Optional[_Union[RadioMap, _Mapping]] = ..., std_db: _Optional[_Union[Float32Grid, _Mapping]] = ..., samples: _Optional[int] = ..., cells_observed: _Optional[int] = ..., prior_db: _Optional[float] = ..., prior_corr_m: _Optional[float] = ..., created_unix_ms: _Optional[int] = ...) -> None: ...
