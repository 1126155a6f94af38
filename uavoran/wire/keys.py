"""The Zenoh key expressions of the system (the table in docs/wire.md, "Key expressions"),
spelled here only.

Every service builds its keys with these functions; no other module writes a key string.
An id used as a key chunk must be non-empty, not ``.`` or ``..``, and free of ``/ * $ ? #``,
whitespace and control characters (NUL included); :data:`ANY` (``*``) is accepted where a
function is used to subscribe to all ids.

| key | function |
| --- | --- |
| ``oran/v1/uav/{uav_id}/telemetry`` | :func:`uav_telemetry` |
| ``oran/v1/uav/{uav_id}/mission`` | :func:`uav_mission` |
| ``oran/v1/uav/{uav_id}/mission/result`` | :func:`uav_mission_result` |
| ``oran/v1/uav/{uav_id}/mission/status`` | :func:`uav_mission_status` |
| ``oran/v1/uav/{uav_id}/alive`` | :func:`uav_alive` |
| ``oran/v1/sdl/models/{model_id}`` | :func:`sdl_model`, ``_latest``, ``_list`` |
| ``oran/v1/sdl/upload/{kind}`` | :func:`sdl_upload`, :func:`sdl_upload_any` |
| ``oran/v1/sdl/radiomaps/{scenario}`` | :func:`sdl_radiomap` |
| ``oran/v1/sdl/scenarios/{scenario}`` | :func:`sdl_scenario` |
| ``oran/v1/sdl/measured/{scenario}`` | :func:`sdl_measured` |
| ``oran/v1/sdl/fused/{scenario}`` | :func:`sdl_fused` |
| ``oran/v1/registry/events`` | :func:`registry_events` |
| ``oran/v1/xapp/action`` | :func:`xapp_action` |
"""

from __future__ import annotations

import re
from enum import StrEnum
from typing import TYPE_CHECKING

from uavoran.wire.errors import WireError

if TYPE_CHECKING:
    import zenoh

ROOT = "oran/v1"
"""Prefix of every key: the system and the version of its wire contract."""

ANY = "*"
"""Wildcard for one key chunk: ``uav_telemetry(ANY)`` is ``oran/v1/uav/*/telemetry``."""

LATEST = "latest"
"""Reserved model id chunk: ``oran/v1/sdl/models/latest`` answers the newest model."""

SCENARIO_PARAM = "scenario"
"""Selector parameter of the ``latest`` model query: the scenario the model was trained in."""

WEIGHTS_PARAM = "weights"
"""Selector parameter of model queries: ``weights=false`` answers the metadata only."""

VERSION_PARAM = "version"
"""Selector parameter of fused-map queries: that version (default: the newest)."""

AFTER_STEP_PARAM = "after_step"
"""Selector parameter of telemetry queries: the steps after this one (default -1: all)."""

_UAV = f"{ROOT}/uav"
_SDL = f"{ROOT}/sdl"
_SDL_MODELS = f"{_SDL}/models"
_SDL_UPLOAD = f"{_SDL}/upload"
_SDL_RADIOMAPS = f"{_SDL}/radiomaps"
_SDL_SCENARIOS = f"{_SDL}/scenarios"
_SDL_TELEMETRY = f"{_SDL}/telemetry"
_SDL_MEASURED = f"{_SDL}/measured"
_SDL_FUSED = f"{_SDL}/fused"
_BAD_CHUNK = re.compile(r"[/*$?#\s\x00-\x1f\x7f-\x9f]")
_DOTS = (".", "..")


class UploadKind(StrEnum):
    """What an upload on ``oran/v1/sdl/upload/{kind}`` carries (the message in brackets)."""

    MODELS = "models"  # ModelArtifact
    TRAININGS = "trainings"  # TrainingRecord
    MISSIONS = "missions"  # Mission
    MISSION_RESULTS = "missions/results"  # MissionResult
    RADIOMAPS = "radiomaps"  # RadioMap
    FUSED_MAPS = "fusedmaps"  # FusedMap
    SCENARIOS = "scenarios"  # Scenario
    TELEMETRY = "telemetry"  # TelemetryBatch


def chunk(value: str, what: str, *, wildcard: bool = False) -> str:
    """``value`` checked as one key chunk (an id); a :class:`WireError` naming ``what`` if not."""
    if wildcard and value == ANY:
        return value
    if not value or value in _DOTS or value.startswith("@") or _BAD_CHUNK.search(value):
        raise WireError(
            f"invalid {what} {value[:40]!r}: must be non-empty, not . or .., not start with @ "
            "(a verbatim chunk in Zenoh's key grammar, which no wildcard matches), without "
            "/ * $ ? #, spaces or control characters"
        )
    return value


def uav_telemetry(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/telemetry``: Telemetry published by a UAV every step."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/telemetry"


def uav_mission(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/mission``: a Mission published by the rApp to a UAV."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/mission"


def uav_mission_result(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/mission/result``: the MissionResult published by the UAV."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/mission/result"


def uav_mission_status(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/mission/status``: MissionStatus published by the UAV as its
    mission moves from phase to phase."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/mission/status"


def uav_mission_cancel(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/mission/cancel``: MissionCancel published by the rApp."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/mission/cancel"


def uav_alive(uav_id: str) -> str:
    """``oran/v1/uav/{uav_id}/alive``: the liveliness token of a running UAV agent."""
    return f"{_UAV}/{chunk(uav_id, 'uav id', wildcard=True)}/alive"


def uav_id_of(key_expr: str | zenoh.KeyExpr) -> str:
    """The ``{uav_id}`` chunk of any ``oran/v1/uav/{uav_id}/...`` key; WireError otherwise."""
    parts = str(key_expr).split("/")
    if len(parts) < 4 or "/".join(parts[:3]) != _UAV:
        raise WireError(f"{key_expr!r} is not a UAV key ({_UAV}/{{uav_id}}/...)")
    return chunk(parts[3], "uav id")


def sdl_model(model_id: str, *, weights: bool = True) -> str:
    """``oran/v1/sdl/models/{model_id}``: the ModelArtifact of one model (queryable);
    with ``weights=False`` the selector ``...?weights=false`` asks for the metadata only."""
    if model_id == LATEST:
        raise WireError(f"{LATEST!r} is reserved; use sdl_model_latest()")
    key = f"{_SDL_MODELS}/{chunk(model_id, 'model id', wildcard=True)}"
    return key if weights else f"{key}?{WEIGHTS_PARAM}=false"


def sdl_model_latest(scenario: str | None = None, *, weights: bool = True) -> str:
    """Selector of the newest model, of ``scenario`` if given:
    ``oran/v1/sdl/models/latest?scenario=base`` (``;weights=false`` for metadata only; Zenoh
    separates selector parameters with ``;``)."""
    params = []
    if scenario is not None:
        params.append(f"{SCENARIO_PARAM}={chunk(scenario, 'scenario')}")
    if not weights:
        params.append(f"{WEIGHTS_PARAM}=false")
    return f"{_SDL_MODELS}/{LATEST}" + (f"?{';'.join(params)}" if params else "")


def sdl_model_list(scenario: str | None = None) -> str:
    """Selector listing stored models (metadata only, one reply each; replies may arrive in
    any order, sort them by ``created_unix_ms``), of ``scenario`` if given:
    ``oran/v1/sdl/models/*`` or ``oran/v1/sdl/models/*?scenario=base``."""
    key = f"{_SDL_MODELS}/{ANY}"
    return key if scenario is None else f"{key}?{SCENARIO_PARAM}={chunk(scenario, 'scenario')}"


def model_id_of(key_expr: str | zenoh.KeyExpr) -> str:
    """The ``{model_id}`` chunk (or ``latest``) of an ``oran/v1/sdl/models/...`` key."""
    prefix = f"{_SDL_MODELS}/"
    key = str(key_expr)
    if not key.startswith(prefix):
        raise WireError(f"{key!r} is not a model key ({prefix}{{model_id}})")
    return chunk(key[len(prefix) :], "model id")


def sdl_radiomap(scenario: str) -> str:
    """``oran/v1/sdl/radiomaps/{scenario}``: the RadioMap of a scenario (queryable)."""
    return f"{_SDL_RADIOMAPS}/{chunk(scenario, 'scenario', wildcard=True)}"


def sdl_measured(scenario: str) -> str:
    """``oran/v1/sdl/measured/{scenario}``: what flights measured in a scenario, one
    MeasuredLayer on its radio map's grid (queryable)."""
    return f"{_SDL_MEASURED}/{chunk(scenario, 'scenario', wildcard=True)}"


def sdl_fused(scenario: str, version: int | None = None) -> str:
    """``oran/v1/sdl/fused/{scenario}``: the newest FusedMap of a scenario, or with
    ``version`` that version (queryable)."""
    key = f"{_SDL_FUSED}/{chunk(scenario, 'scenario', wildcard=True)}"
    return key if version is None else f"{key}?{VERSION_PARAM}={int(version)}"


def sdl_scenario(scenario: str) -> str:
    """``oran/v1/sdl/scenarios/{scenario}``: a registered Scenario with its radio map
    (queryable); ``sdl_scenario(ANY)`` lists the registered ones, without their maps."""
    return f"{_SDL_SCENARIOS}/{chunk(scenario, 'scenario', wildcard=True)}"


def sdl_telemetry(uav_id: str, mission_id: str, after_step: int | None = None) -> str:
    """``oran/v1/sdl/telemetry/{uav_id}/{mission_id}``: the stored telemetry of a mission,
    one TelemetryBatch in step order (queryable); with ``after_step``, the steps after it
    (what a viewer whose link was down missed)."""
    uav = chunk(uav_id, "uav id", wildcard=True)
    key = f"{_SDL_TELEMETRY}/{uav}/{chunk(mission_id, 'mission id', wildcard=True)}"
    return key if after_step is None else f"{key}?{AFTER_STEP_PARAM}={int(after_step)}"


def telemetry_query_of(key_expr: str | zenoh.KeyExpr) -> tuple[str, str]:
    """The ``(uav_id, mission_id)`` of an ``oran/v1/sdl/telemetry/{uav_id}/{mission_id}``
    key; WireError otherwise."""
    prefix = f"{_SDL_TELEMETRY}/"
    key = str(key_expr)
    parts = key[len(prefix) :].split("/") if key.startswith(prefix) else []
    if len(parts) != 2:
        raise WireError(f"{key!r} is not a telemetry key ({prefix}{{uav_id}}/{{mission_id}})")
    return chunk(parts[0], "uav id"), chunk(parts[1], "mission id")


def scenario_of(key_expr: str | zenoh.KeyExpr) -> str:
    """The ``{scenario}`` chunk of an ``oran/v1/sdl/radiomaps/{scenario}``,
    ``oran/v1/sdl/scenarios/{scenario}``, ``oran/v1/sdl/measured/{scenario}`` or
    ``oran/v1/sdl/fused/{scenario}`` key."""
    key = str(key_expr)
    prefixes = (_SDL_RADIOMAPS, _SDL_SCENARIOS, _SDL_MEASURED, _SDL_FUSED)
    for prefix in (f"{p}/" for p in prefixes):
        if key.startswith(prefix):
            return chunk(key[len(prefix) :], "scenario")
    raise WireError(
        f"{key!r} is not a radio map, scenario, measured-layer or fused-map key "
        f"({', '.join(f'{p}/{{scenario}}' for p in prefixes)})"
    )


def sdl_upload(kind: UploadKind) -> str:
    """``oran/v1/sdl/upload/{kind}``: acknowledged uploads of one kind (queryable)."""
    return f"{_SDL_UPLOAD}/{UploadKind(kind).value}"


def sdl_upload_any() -> str:
    """``oran/v1/sdl/upload/**``: the SDL's one queryable for every upload kind."""
    return f"{_SDL_UPLOAD}/**"


def upload_kind_of(key_expr: str | zenoh.KeyExpr) -> UploadKind:
    """The :class:`UploadKind` of an ``oran/v1/sdl/upload/{kind}`` key; WireError otherwise."""
    prefix = f"{_SDL_UPLOAD}/"
    key = str(key_expr)
    try:
        if not key.startswith(prefix):
            raise ValueError
        return UploadKind(key[len(prefix) :])
    except ValueError:
        kinds = ", ".join(sdl_upload(k) for k in UploadKind)
        raise WireError(f"{key!r} is not an upload key; known: {kinds}") from None


def registry_events() -> str:
    """``oran/v1/registry/events``: ModelRegistered, published when a model is stored."""
    return f"{ROOT}/registry/events"


def xapp_action() -> str:
    """``oran/v1/xapp/action``: ActionRequest -> ActionReply (the xApp's queryable)."""
    return f"{ROOT}/xapp/action"
