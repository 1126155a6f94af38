"""Idempotent storage of uploads: protobuf message -> validated row, acknowledged by id.

The rule for every kind: an upload whose payload bytes were stored before (same SHA-256)
is a retry and gets the stored id back (``duplicate``); a new payload naming an id that is
already taken is refused (``CODE_ALREADY_EXISTS``); an upload that names no id gets one
derived from its payload digest, so its retries map to the same id too.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar, overload

import numpy as np
from google.protobuf.message import Message
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.storage.tables import (
    ID_LENGTH,
    Base,
    FusedMapRow,
    MissionResultRow,
    MissionRow,
    ModelRow,
    RadioMapRow,
    ScenarioRow,
    TrainingRunRow,
)
from uavoran.errors import UserError
from uavoran.radio.wire import grid_from_proto, radiomap_from_proto
from uavoran.wire import keys
from uavoran.wire.codec import parse
from uavoran.wire.errors import WireError
from uavoran.wire.messages import (
    Error,
    FusedMap,
    Mission,
    MissionResult,
    ModelArtifact,
    RadioMap,
    Scenario,
    TelemetryBatch,
    TrainingRecord,
    UploadAck,
)


class Rejected(Exception):
    """A request the SDL refuses; ``code`` is the ``Error.CODE_*`` of its error reply."""

    def __init__(self, code: Error.Code, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class Stored:
    """What an upload left in the store.

    Attributes:
        kind: the upload kind.
        id: the stored row's id.
        sha256: SHA-256 (hex) of the stored content (weights for models, payload otherwise).
        duplicate: True when the payload was already stored (nothing written).
        size_bytes: payload size [bytes].
    """

    kind: keys.UploadKind
    id: str
    sha256: str
    duplicate: bool
    size_bytes: int

    def ack(self) -> UploadAck:
        """The ``UploadAck`` reply."""
        return UploadAck(
            kind=self.kind.value,
            id=self.id,
            sha256=self.sha256,
            duplicate=self.duplicate,
            size_bytes=self.size_bytes,
        )


def now_unix_ms() -> int:
    """Wall-clock time [ms since the Unix epoch]."""
    return time.time_ns() // 1_000_000


def _invalid(message: str) -> Rejected:
    return Rejected(Error.CODE_INVALID_ARGUMENT, message)


@overload
def valid_id(value: str, what: str, *, required: Literal[True] = True) -> str: ...
@overload
def valid_id(value: str, what: str, *, required: bool) -> str | None: ...
def valid_id(value: str, what: str, *, required: bool = True) -> str | None:
    """``value`` checked as an id (a key chunk of at most ``ID_LENGTH`` characters); None
    for an empty optional one."""
    if not value and not required:
        return None
    try:
        keys.chunk(value, what)
    except WireError as exc:
        raise _invalid(str(exc)) from None
    if len(value) > ID_LENGTH or value == keys.LATEST:
        raise _invalid(f"invalid {what} {value[:40]!r}: reserved or longer than {ID_LENGTH}")
    return value


def check_text(message: Message, where: str = "") -> None:
    """Refuse a NUL character in any string field of ``message`` (nested ones included):
    PostgreSQL's text cannot hold one, and no field of the contract needs it."""
    for field, value in message.ListFields():
        values = value if field.is_repeated else [value]
        name = f"{where}{field.name}"
        if field.type == field.TYPE_STRING and any("\x00" in v for v in values):
            raise _invalid(f"{name} holds a NUL character")
        if field.type == field.TYPE_MESSAGE:
            for v in values:
                check_text(v, f"{name}.")


def _reject_constant(name: str) -> None:
    raise ValueError(f"{name} is not JSON")


def json_object(text: str, what: str) -> dict[str, Any]:
    """A JSON object field (``{}`` when empty); NaN and Infinity are refused."""
    if not text:
        return {}
    try:
        value = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise _invalid(f"{what} is not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise _invalid(f"{what} must be a JSON object")
    return value


def finite_or_none(values: Any) -> list[float | None]:
    """Floats for a JSON column; NaN and infinities (which JSON lacks) become None."""
    return [v if math.isfinite(v) else None for v in values]


def check_safetensors(data: bytes) -> None:
    """Refuse anything but a safetensors file: an 8-byte header size, then a JSON header."""
    if len(data) < 8:
        raise _invalid("safetensors is empty or truncated")
    (header_len,) = struct.unpack("<Q", data[:8])
    if header_len > len(data) - 8:
        raise _invalid("safetensors header size exceeds the data: not a safetensors file")
    try:
        header = json.loads(data[8 : 8 + header_len])
    except ValueError:
        raise _invalid("safetensors header is not JSON: not a safetensors file") from None
    if not isinstance(header, dict):
        raise _invalid("safetensors header is not a JSON object")


# ---------------------------------------------------------------- one builder per kind
# A builder turns a parsed message into (row id, row to insert, content sha256); it raises
# Rejected for invalid content. It runs inside the session (to check references).


def _model(session: Session, m: ModelArtifact, digest: str) -> tuple[str, Base, str]:
    valid_id(m.scenario, "scenario")
    model_id = valid_id(m.model_id, "model id", required=False) or f"m-{digest[:16]}"
    parent = valid_id(m.parent_model_id, "parent model id", required=False)
    check_safetensors(m.safetensors)
    sha = hashlib.sha256(m.safetensors).hexdigest()
    if m.sha256 and m.sha256.lower() != sha:
        raise _invalid(f"sha256 {m.sha256} does not match the safetensors bytes ({sha})")
    if parent is not None and session.get(ModelRow, parent) is None:
        raise Rejected(Error.CODE_NOT_FOUND, f"parent model {parent!r} is not stored")
    row = ModelRow(
        id=model_id,
        scenario=m.scenario,
        parent_id=parent,
        sha256=sha,
        size_bytes=len(m.safetensors),
        config=json_object(m.config_json, "config_json"),
        metrics=json_object(m.metrics_json, "metrics_json"),
        created_unix_ms=m.created_unix_ms or now_unix_ms(),
        withheld=m.withheld,
        weights=m.safetensors,
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return model_id, row, sha


def _scalars(message: Message) -> dict[str, Any]:
    """Scalar fields of a flat message; unset ``optional`` fields as None."""
    out: dict[str, Any] = {}
    for field in message.DESCRIPTOR.fields:
        unset = field.has_presence and not message.HasField(field.name)
        value = None if unset else getattr(message, field.name)
        out[field.name] = None if isinstance(value, float) and not math.isfinite(value) else value
    return out


def _training(_session: Session, t: TrainingRecord, digest: str) -> tuple[str, Base, str]:
    run_id = valid_id(t.run_id, "run id", required=False) or f"t-{digest[:16]}"
    valid_id(t.scenario, "scenario")
    if not t.energy_method:
        raise _invalid("energy_method is required: say how energy_wh was obtained")
    if t.seed >= 2**63:
        raise _invalid(f"seed {t.seed} does not fit a signed 64-bit integer")
    curve = {f.name: list(getattr(t.curve, f.name)) for f in t.curve.DESCRIPTOR.fields}
    lengths = {name: len(values) for name, values in curve.items() if values}
    if len(set(lengths.values())) > 1:
        raise _invalid(f"curve arrays differ in length: {lengths}")
    for name, values in curve.items():
        if values and isinstance(values[0], float):
            curve[name] = finite_or_none(values)
    row = TrainingRunRow(
        id=run_id,
        scenario=t.scenario,
        model_id=valid_id(t.model_id, "model id", required=False),
        parent_model_id=valid_id(t.parent_model_id, "parent model id", required=False),
        mission_id=valid_id(t.mission_id, "mission id", required=False),
        uav_id=valid_id(t.uav_id, "uav id", required=False),
        episodes=t.episodes,
        seed=t.seed,
        config=json_object(t.config_json, "config_json"),
        curve=curve,
        energy_wh=t.energy_wh,
        energy_method=t.energy_method,
        energy_measured=t.energy_measured,
        wall_time_s=t.wall_time_s,
        metrics=_scalars(t.metrics),
        started_unix_ms=t.started_unix_ms,
        finished_unix_ms=t.finished_unix_ms,
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return run_id, row, digest


def _mission(_session: Session, m: Mission, digest: str) -> tuple[str, Base, str]:
    mission_id = valid_id(m.mission_id, "mission id", required=False) or f"x-{digest[:16]}"
    area = _scalars(m.target_area) if m.HasField("target_area") else None
    row = MissionRow(
        id=mission_id,
        uav_id=valid_id(m.uav_id, "uav id"),
        scenario=valid_id(m.scenario, "scenario"),
        users_xy_m=[[u.x_m, u.y_m] for u in m.users],
        target_area=area,
        target_x_m=m.target.x_m if m.HasField("target") else None,
        target_y_m=m.target.y_m if m.HasField("target") else None,
        start_x_m=m.start.x_m if m.HasField("start") else None,
        start_y_m=m.start.y_m if m.HasField("start") else None,
        base_model_id=valid_id(m.base_model_id, "base model id", required=False),
        finetune_episodes=m.finetune_episodes,
        tolerance_m=m.tolerance_m,
        map_version=m.map_version,
        created_unix_ms=m.created_unix_ms or now_unix_ms(),
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return mission_id, row, digest


def _mission_result(_session: Session, r: MissionResult, digest: str) -> tuple[str, Base, str]:
    mission_id = valid_id(r.mission_id, "mission id")
    row = MissionResultRow(
        id=mission_id,
        uav_id=valid_id(r.uav_id, "uav id"),
        scenario=valid_id(r.scenario, "scenario"),
        model_id=valid_id(r.model_id, "model id", required=False),
        training_run_id=valid_id(r.training_run_id, "training run id", required=False),
        reached=r.reached,
        steps=r.steps,
        outage_events=r.outage_events,
        cost=r.cost,
        optimal_cost=r.optimal_cost if r.HasField("optimal_cost") else None,
        trajectory_xy_m=[[p.x_m, p.y_m] for p in r.trajectory],
        energy_wh=r.energy_wh,
        xapp_actions=r.xapp_actions,
        local_fallback_actions=r.local_fallback_actions,
        started_unix_ms=r.started_unix_ms,
        finished_unix_ms=r.finished_unix_ms,
        finetuned_model_id=valid_id(r.finetuned_model_id, "fine-tuned model id", required=False),
        finetune_promoted=r.finetune_promoted,
        gate_detail=r.gate_detail,
        map_version=r.map_version,
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return mission_id, row, digest


def _radiomap(_session: Session, m: RadioMap, digest: str) -> tuple[str, RadioMapRow, str]:
    name = valid_id(m.name, "radio map name")
    try:
        radio_map = radiomap_from_proto(m)
    except WireError as exc:
        raise _invalid(str(exc)) from None
    ny, nx = radio_map.shape
    row = RadioMapRow(
        name=name,
        ny=ny,
        nx=nx,
        cell_size_m=radio_map.cell_size_m,
        origin_x_m=radio_map.origin_m[0],
        origin_y_m=radio_map.origin_m[1],
        altitude_m=radio_map.altitude_m,
        source=str(radio_map.meta.get("source", "upload")),
        message=m.SerializeToString(),
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return name, row, digest


def fused_map_id(scenario: str, version: int) -> str:
    """The row id of version ``version`` of ``scenario``'s fused map."""
    return f"{scenario}@{version}"


def _fused_map(session: Session, m: FusedMap, digest: str) -> tuple[str, FusedMapRow, str]:
    """A version of a scenario's fused map: a valid map named like the scenario, a standard
    deviation >= 0 on its grid, a finite prior; version 1, or the one after a stored version
    (versions count up without gaps)."""
    scenario = valid_id(m.scenario, "scenario")
    if m.radio_map.name != scenario:
        raise _invalid(f"radio_map.name {m.radio_map.name[:40]!r} is not the scenario's")
    try:
        radio_map = radiomap_from_proto(m.radio_map)
        std_db = grid_from_proto(m.std_db, "std_db")
    except WireError as exc:
        raise _invalid(str(exc)) from None
    if std_db.shape != radio_map.shape or not (np.isfinite(std_db).all() and std_db.min() >= 0):
        raise _invalid(f"std_db must be finite, >= 0 and on the map's {radio_map.shape} grid")
    for name in ("prior_db", "prior_corr_m"):
        if not (math.isfinite(getattr(m, name)) and getattr(m, name) > 0):
            raise _invalid(f"{name} must be a finite number > 0, got {getattr(m, name)!r}")
    if m.version < 1:
        raise _invalid("version must be >= 1")
    row_id = fused_map_id(scenario, m.version)
    if m.version > 1 and session.get(FusedMapRow, fused_map_id(scenario, m.version - 1)) is None:
        raise _invalid(
            f"version {m.version} of {scenario!r}: version {m.version - 1} is not stored"
        )
    row = FusedMapRow(
        id=row_id,
        scenario=scenario,
        version=m.version,
        samples=m.samples,
        cells_observed=m.cells_observed,
        created_unix_ms=m.created_unix_ms or now_unix_ms(),
        message=m.SerializeToString(),
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    return row_id, row, digest


def _scenario(session: Session, m: Scenario, digest: str) -> tuple[str, Base, str]:
    """A registered scenario, checked as a scenario file is; its map is stored with it (in
    ``radio_maps``, under the scenario's name) unless that very map is stored already."""
    # the scenario checks on first need only: they load the scenario library (numba, scipy)
    from uavoran.env.wire import scenario_from_proto

    name = valid_id(m.name, "scenario name")
    try:
        scenario, _radio_map = scenario_from_proto(m)
    except (UserError, WireError) as exc:
        raise _invalid(str(exc)) from None
    if m.radio_map.name != name:
        raise _invalid(f"radio_map.name {m.radio_map.name[:40]!r} is not the scenario's {name!r}")
    row = ScenarioRow(
        name=name,
        description=scenario.description,
        launch_area=scenario.launch_area.to_dict(),
        target_area=scenario.target_area.to_dict(),
        max_steps=scenario.max_steps,
        upload_sha256=digest,
        stored_unix_ms=now_unix_ms(),
    )
    if session.get(ScenarioRow, name) is not None:
        return name, row, digest  # refused or acked by the caller, as any id taken
    map_digest = hashlib.sha256(m.radio_map.SerializeToString()).hexdigest()
    stored_map = session.get(RadioMapRow, name)
    if stored_map is None:
        row.radio_map = _radiomap(session, m.radio_map, map_digest)[1]
    elif stored_map.upload_sha256 != map_digest:
        raise Rejected(
            Error.CODE_ALREADY_EXISTS,
            f"radio map {name!r} is already stored with different content",
        )
    return name, row, digest


Uploaded = (
    ModelRow
    | TrainingRunRow
    | MissionRow
    | MissionResultRow
    | RadioMapRow
    | FusedMapRow
    | ScenarioRow
)
"""A row an upload lands in (each keeps its payload's ``upload_sha256``)."""
Builder = Callable[[Session, Any, str], tuple[str, Base, str]]
KINDS: dict[keys.UploadKind, tuple[type[Message], type[Uploaded], Builder]] = {
    keys.UploadKind.MODELS: (ModelArtifact, ModelRow, _model),
    keys.UploadKind.TRAININGS: (TrainingRecord, TrainingRunRow, _training),
    keys.UploadKind.MISSIONS: (Mission, MissionRow, _mission),
    keys.UploadKind.MISSION_RESULTS: (MissionResult, MissionResultRow, _mission_result),
    keys.UploadKind.RADIOMAPS: (RadioMap, RadioMapRow, _radiomap),
    keys.UploadKind.FUSED_MAPS: (FusedMap, FusedMapRow, _fused_map),
    keys.UploadKind.SCENARIOS: (Scenario, ScenarioRow, _scenario),
}
"""Per upload kind: the message it carries, the table it lands in, its row builder."""


def message_type(kind: keys.UploadKind) -> type[Message]:
    """The protobuf message an upload of ``kind`` carries."""
    if kind is keys.UploadKind.TELEMETRY:  # stored by the telemetry writer, not a row per upload
        return TelemetryBatch
    return KINDS[kind][0]


def _content_sha(row: Any) -> str:
    return row.sha256 if isinstance(row, ModelRow) else row.upload_sha256


def _row_id(row: Any) -> str:
    return row.name if isinstance(row, RadioMapRow | ScenarioRow) else row.id


_Row = TypeVar("_Row", bound=Base)


def _get(session: Session, table: type[_Row], row_id: str) -> _Row | None:
    """``session.get``, the row typed as one of ``table``'s (of a table chosen at run time)."""
    return session.get(table, row_id)


def store(sessions: sessionmaker[Session], kind: keys.UploadKind, payload: bytes) -> Stored:
    """Store one upload (its payload: the serialized message of ``kind``).

    Raises:
        Rejected: malformed payload, invalid content, or an id taken by other content.
    """
    message_cls, table, build = KINDS[kind]
    try:
        message = parse(message_cls, payload)
    except WireError as exc:
        raise _invalid(str(exc)) from None
    check_text(message)
    digest = hashlib.sha256(payload).hexdigest()
    for _attempt in range(2):  # a second pass settles a race with a concurrent equal upload
        with sessions() as session:
            existing = session.scalar(select(table).where(table.upload_sha256 == digest))
            if existing is not None:
                return Stored(kind, _row_id(existing), _content_sha(existing), True, len(payload))
            row_id, row, content_sha = build(session, message, digest)
            same_id = _get(session, table, row_id)
            if same_id is not None and same_id.upload_sha256 == digest:
                # an equal upload (or the same message published) committed meanwhile
                return Stored(kind, row_id, _content_sha(same_id), True, len(payload))
            if same_id is not None:
                raise Rejected(
                    Error.CODE_ALREADY_EXISTS,
                    f"{kind.value} {row_id!r} is already stored with different content",
                )
            session.add(row)
            try:
                session.commit()
            except IntegrityError:
                session.rollback()
                continue
            return Stored(kind, row_id, content_sha, False, len(payload))
    raise Rejected(Error.CODE_INTERNAL, f"{kind.value}: concurrent conflicting uploads")
