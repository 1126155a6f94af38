# ruff: noqa
# fmt: off
from uavoran.wire import common_pb2 as _common_pb2
from uavoran.wire import radiomap_pb2 as _radiomap_pb2
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Scenario(_message.Message):
    __slots__ = ("name", "description", "launch_area", "target_area", "max_steps", "radio_map")
    NAME_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    LAUNCH_AREA_FIELD_NUMBER: _ClassVar[int]
    TARGET_AREA_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    RADIO_MAP_FIELD_NUMBER: _ClassVar[int]
    name: str
    description: str
    launch_area: _common_pb2.Area
    target_area: _common_pb2.Area
    max_steps: int
    radio_map: _radiomap_pb2.RadioMap
    def __init__(self, name: _Optional[str] = ..., description: _Optional[str] = ..., launch_area: _Optional[_Union[_common_pb2.Area, _Mapping]] = ..., target_area: _Optional[_Union[_common_pb2.Area, _Mapping]] = ..., max_steps: _Optional[int] = ..., radio_map: _Optional[_Union[_radiomap_pb2.RadioMap, _Mapping]] = ...) -> None: ...
