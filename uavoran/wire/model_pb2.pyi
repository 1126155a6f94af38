# ruff: noqa
# fmt: off
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class ModelArtifact(_message.Message):
    __slots__ = ("model_id", "scenario", "parent_model_id", "sha256", "config_json", "metrics_json", "created_unix_ms", "safetensors", "size_bytes", "withheld")
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    PARENT_MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    METRICS_JSON_FIELD_NUMBER: _ClassVar[int]
    CREATED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    SAFETENSORS_FIELD_NUMBER: _ClassVar[int]
    SIZE_BYTES_FIELD_NUMBER: _ClassVar[int]
    WITHHELD_FIELD_NUMBER: _ClassVar[int]
    model_id: str
    scenario: str
    parent_model_id: str
    sha256: str
    config_json: str
    metrics_json: str
    created_unix_ms: int
    safetensors: bytes
    size_bytes: int
    withheld: bool
    def __init__(self, model_id: _Optional[str] = ..., scenario: _Optional[str] = ..., parent_model_id: _Optional[str] = ..., sha256: _Optional[str] = ..., config_json: _Optional[str] = ..., metrics_json: _Optional[str] = ..., created_unix_ms: _Optional[int] = ..., safetensors: _Optional[bytes] = ..., size_bytes: _Optional[int] = ..., withheld: _Optional[bool] = ...) -> None: ...

class ModelRegistered(_message.Message):
    __slots__ = ("model_id", "scenario", "parent_model_id", "sha256", "created_unix_ms", "size_bytes", "withheld")
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    PARENT_MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    CREATED_UNIX_MS_FIELD_NUMBER: _ClassVar[int]
    SIZE_BYTES_FIELD_NUMBER: _ClassVar[int]
    WITHHELD_FIELD_NUMBER: _ClassVar[int]
    model_id: str
    scenario: str
    parent_model_id: str
    sha256: str
    created_unix_ms: int
    size_bytes: int
    withheld: bool
    def __init__(self, model_id: _Optional[str] = ..., scenario: _Optional[str] = ..., parent_model_id: _Optional[str] = ..., sha256: _Optional[str] = ..., created_unix_ms: _Optional[int] = ..., size_bytes: _Optional[int] = ..., withheld: _Optional[bool] = ...) -> None: ...
