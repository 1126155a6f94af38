"""Garbage on every Zenoh key of the system, all services running (SDL, xApp, rApp, one UAV
agent): random bytes, truncated valid messages, wrong or missing encodings and empty payloads
on each queryable (an ``Error`` reply, ``CODE_INVALID_ARGUMENT``) and each subscribed key (a
logged drop by every subscriber of that key); then each service proves it is alive with a
valid request. ``test_every_key_of_the_contract_is_swept`` fails when ``uavoran.wire.keys``
grows a key this sweep does not cover.

Per-service tests of single cases stay where they are (``sdl/test_sdl_zenoh.py``,
``near_rt_ric/test_xapp_zenoh.py``, ``near_rt_ric/test_xapp_reload.py``,
``non_rt_ric/test_rapp_missions.py``, ``non_rt_ric/test_rapp_dashboard.py``); this one is
the systematic sweep over the whole contract.
"""

from __future__ import annotations

import inspect
import logging
from collections.abc import Callable
from dataclasses import dataclass

import httpx
import numpy as np
import pytest
import zenoh
from google.protobuf.message import Message

from tests.support import factories
from tests.support.everything import Everything
from tests.support.loopback import collect, wait_until
from tests.support.models import OBS_DIM
from uavoran.radio.wire import radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import (
    ActionReply,
    ActionRequest,
    Error,
    Mission,
    MissionCancel,
    MissionStatus,
    ModelRegistered,
    Telemetry,
    TelemetryBatch,
)
from uavoran.wire.query import request, upload

Kind = keys.UploadKind
UAV = "sweep-uav"


@dataclass(frozen=True)
class Garbage:
    """One bad payload: what it is, its bytes (None: no payload) and its encoding."""

    name: str
    data: bytes | None
    encoding: zenoh.Encoding | None


def garbage(message: Message) -> list[Garbage]:
    """Bad payloads for a key that expects ``message``'s type: random bytes and truncations
    of ``message`` that do not parse (checked here), its bytes under a wrong encoding, under
    none and as text, and no bytes at all."""
    message_type = type(message)
    right = codec.encoding_of(message_type)
    valid = message.SerializeToString()

    def unparsable(data: bytes) -> bool:
        try:
            codec.parse(message_type, data)
        except WireError:
            return True
        return False

    rng = np.random.default_rng(8)
    randoms = (rng.bytes(n) for n in (1, 2, 7, 64, 300, 4096) for _ in range(20))
    random = [data for data in randoms if unparsable(data)][:4]
    cuts = [n for n in range(len(valid) - 1, 0, -1) if unparsable(valid[:n])][:3]
    wrong = codec.encoding_of(Error if message_type is not Error else Telemetry)
    assert len(random) == 4 and cuts, f"no bad bytes found for {message_type.__name__}"
    return [
        *(Garbage(f"random {len(data)} bytes", data, right) for data in random),
        *(Garbage(f"truncated to {n} of {len(valid)} bytes", valid[:n], right) for n in cuts),
        Garbage("wrong encoding", valid, wrong),
        Garbage("no encoding", valid, None),
        Garbage("text/plain", valid, zenoh.Encoding.TEXT_PLAIN),
        Garbage("no payload", None, right),
    ]


def answers(session: zenoh.Session, key: str, bad: Garbage) -> list[zenoh.Reply]:
    """Every reply to a query on ``key`` carrying ``bad``."""
    options: dict[str, object] = {"timeout": 10.0}
    if bad.data is not None:
        options["payload"] = bad.data
    if bad.encoding is not None:
        options["encoding"] = bad.encoding
    return list(session.get(key, **options))


def refusal(session: zenoh.Session, key: str, bad: Garbage) -> Error:
    """The one Error reply to ``bad`` on ``key`` (AssertionError if it is anything else)."""
    replies = answers(session, key, bad)
    assert len(replies) == 1 and replies[0].err is not None, f"{key} <- {bad.name}: {replies}"
    return codec.decode(Error, replies[0].err.payload, replies[0].err.encoding)


# ------------------------------------------------------------------------- the contract
QUERIED: dict[str, Message] = {
    keys.sdl_upload(Kind.MODELS): factories.artifact("m-sweep"),
    keys.sdl_upload(Kind.TRAININGS): factories.training("run-sweep"),
    keys.sdl_upload(Kind.MISSIONS): factories.mission("x-sweep"),
    keys.sdl_upload(Kind.MISSION_RESULTS): factories.mission_result("x-sweep"),
    keys.sdl_upload(Kind.RADIOMAPS): radiomap_to_proto(factories.radio_map("sweep")),
    keys.sdl_upload(Kind.FUSED_MAPS): factories.fused_map("sweep"),
    keys.sdl_upload(Kind.SCENARIOS): factories.scenario("sweep-city"),
    keys.sdl_upload(Kind.TELEMETRY): TelemetryBatch(samples=[factories.telemetry(0, UAV)]),
    keys.xapp_action(): ActionRequest(uav_id=UAV, scenario="base", observation=[0.5] * OBS_DIM),
}
"""Queryables that read their payload: key -> a valid message of the type they expect."""

SDL_STORE = "services.shared_data_layer.bus.subscribers"
SDL_TELEMETRY = "services.shared_data_layer.storage.telemetry"
RAPP = "services.non_rt_ric.bus.missions"
XAPP = "services.near_rt_ric.bus.subscribers"
UAV_AGENT = "services.uav_oru.app"


@dataclass(frozen=True)
class Subscribed:
    """A key some services subscribe to: a valid message of its type, and who must log a
    drop of each bad sample (logger name -> records; the rApp's mission board and its UAV
    feed both drop a sample of the keys they share). ``empty_drops``: the same for an empty
    payload, which parses as the message with every field unset: a drop where that default
    breaks the contract (no ids), nothing where it is a valid sample about no mission."""

    key: str
    message: Message
    drops: dict[str, int]
    empty_drops: dict[str, int]


SUBSCRIBED = [
    Subscribed(
        keys.uav_telemetry(UAV),
        factories.telemetry(0, uav_id=UAV),
        {SDL_TELEMETRY: 1, RAPP: 2},
        {SDL_TELEMETRY: 1},
    ),
    Subscribed(
        keys.uav_mission(UAV),
        factories.mission("x-garbage", uav_id=UAV),
        {SDL_STORE: 1, UAV_AGENT: 1},
        {SDL_STORE: 1, UAV_AGENT: 1},
    ),
    Subscribed(
        keys.uav_mission_cancel(UAV),
        MissionCancel(mission_id="x-garbage", uav_id=UAV, reason="sweep"),
        {UAV_AGENT: 1},
        {UAV_AGENT: 1},
    ),
    Subscribed(
        keys.uav_mission_result(UAV),
        factories.mission_result("x-garbage", uav_id=UAV),
        {SDL_STORE: 1, RAPP: 2},
        {SDL_STORE: 1},
    ),
    Subscribed(
        keys.uav_mission_status(UAV),
        MissionStatus(mission_id="x-garbage", uav_id=UAV, phase=MissionStatus.PHASE_FLYING),
        {RAPP: 2},
        {},
    ),
    Subscribed(
        keys.registry_events(),
        ModelRegistered(model_id="m-garbage", scenario="base"),
        {XAPP: 1},
        {XAPP: 1},
    ),
]

SWEPT = {
    "uav_telemetry": "subscribed: SDL (telemetry writer), rApp (mission board, UAV feed)",
    "uav_mission": "subscribed: SDL (stores missions), the UAV agent",
    "uav_mission_result": "subscribed: SDL (stores results), rApp (mission board, UAV feed)",
    "uav_mission_status": "subscribed: rApp (mission board, UAV feed)",
    "uav_mission_cancel": "subscribed: the UAV agent",
    "uav_alive": "liveliness token: no payload to spoil; the UAV answers after the sweep",
    "sdl_model": "queried (no payload read): garbage payloads ignored, bad ids refused",
    "sdl_model_latest": "queried (no payload read): garbage payloads ignored",
    "sdl_model_list": "queried (no payload read): garbage payloads ignored",
    "sdl_radiomap": "queried (no payload read): garbage payloads ignored, bad names refused",
    "sdl_scenario": "queried (no payload read): garbage payloads ignored, bad names refused",
    "sdl_upload": "queried: every upload kind gets every garbage",
    "sdl_telemetry": "queried (no payload read): garbage payloads ignored, bad ids refused",
    "sdl_measured": "queried (no payload read): garbage payloads ignored, bad names refused",
    "sdl_fused": "queried (no payload read): garbage payloads ignored, bad names refused",
    "sdl_upload_any": "queried: an unknown upload kind is refused",
    "registry_events": "subscribed: the xApp (hot reload)",
    "xapp_action": "queried: ActionRequest garbage",
}
"""How each key function of ``uavoran.wire.keys`` is swept."""


def test_every_key_of_the_contract_is_swept() -> None:
    builders = {
        name
        for name, function in inspect.getmembers(keys, inspect.isfunction)
        if function.__module__ == keys.__name__ and not name.endswith("_of") and name != "chunk"
    }
    assert builders == set(SWEPT)


# ------------------------------------------------------------------------------- sweep
def test_garbage_on_every_queryable_gets_an_error_reply(everything: Everything) -> None:
    session = everything.zenoh
    refused = 0
    for key, message in QUERIED.items():
        for bad in garbage(message):
            error = refusal(session, key, bad)
            assert error.code == Error.CODE_INVALID_ARGUMENT, (key, bad.name, error)
            refused += 1
    unknown_kind = keys.sdl_upload_any().replace("**", "bogus")
    assert refusal(session, unknown_kind, garbage(factories.artifact("m"))[0]).code == (
        Error.CODE_INVALID_ARGUMENT
    )
    print(f"\n{refused + 1} garbage queries, each refused with CODE_INVALID_ARGUMENT")
    assert_alive(everything)


def test_queryables_that_read_no_payload_ignore_garbage_and_refuse_bad_ids(
    everything: Everything,
) -> None:
    session, seeded = everything.zenoh, everything.seeded
    read_only = {
        keys.sdl_model(seeded.base_model_id, weights=False): seeded.base_model_id,
        keys.sdl_model_latest("env1", weights=False): seeded.env1_model_id,
        keys.sdl_radiomap(seeded.radio_map): seeded.radio_map,
        keys.sdl_telemetry(UAV, "x-none"): "",  # (an empty batch: nothing stored)
        keys.sdl_measured(seeded.radio_map): seeded.radio_map,
        keys.sdl_fused(seeded.radio_map): seeded.radio_map,
    }
    for key, expected in read_only.items():
        for bad in garbage(Telemetry(uav_id=UAV, step=3)):
            replies = answers(session, key, bad)
            assert len(replies) == 1 and replies[0].ok is not None, (key, bad.name)
            assert expected.encode() in replies[0].ok.payload.to_bytes()
    listed = answers(session, keys.sdl_model_list(), garbage(Telemetry(uav_id=UAV, step=3))[0])
    assert len(listed) == 2 and all(r.ok is not None for r in listed)
    listed = answers(session, keys.sdl_scenario(keys.ANY), garbage(Telemetry(uav_id=UAV))[0])
    assert all(r.ok is not None for r in listed)
    for key in (
        "oran/v1/sdl/models/..",
        "oran/v1/sdl/radiomaps/..",
        "oran/v1/sdl/models/.",
        "oran/v1/sdl/scenarios/..",
        "oran/v1/sdl/measured/..",
        "oran/v1/sdl/fused/..",
        "oran/v1/sdl/telemetry/../x",
        "oran/v1/sdl/telemetry/uav-1/..",
    ):
        assert refusal(session, key, Garbage("none", None, None)).code == (
            Error.CODE_INVALID_ARGUMENT
        )


def test_garbage_on_every_subscribed_key_is_logged_and_dropped(
    everything: Everything, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING)
    session = everything.zenoh
    dropped = 0
    for subscribed in SUBSCRIBED:
        for bad in garbage(subscribed.message):
            expected = subscribed.empty_drops if bad.data is None else subscribed.drops
            caplog.clear()
            session.put(subscribed.key, bad.data or b"", encoding=bad.encoding)
            logged = drops_logged(caplog, subscribed.key)
            assert wait_until(lambda e=expected, f=logged: f() == e, timeout_s=10), (
                subscribed.key,
                bad.name,
                logged(),
            )
            dropped += sum(expected.values())
    print(f"\n{dropped} garbage samples dropped and logged by their subscribers")
    assert_alive(everything)


def drops_logged(caplog: pytest.LogCaptureFixture, key: str) -> Callable[[], dict[str, int]]:
    """Drops logged so far per subscriber logger: warnings naming ``key`` (the xApp's name
    no key: its one key is the registry's)."""

    def count() -> dict[str, int]:
        found: dict[str, int] = {}
        for record in caplog.records:
            message = record.getMessage()
            if record.levelno >= logging.WARNING and (key in message or record.name == XAPP):
                found[record.name] = found.get(record.name, 0) + 1
        return found

    return count


# ------------------------------------------------------------------------ still alive
def assert_alive(everything: Everything) -> None:
    """Each service answers a valid request: the SDL acks an upload and stores telemetry,
    the xApp answers an action, the rApp's REST answers and its board follows a mission's
    status, the UAV agent takes a mission (and fails it: its scenario is unknown)."""
    session, stats = everything.zenoh, everything.sdl.telemetry.stats
    ack = upload(session, Kind.RADIOMAPS, radiomap_to_proto(factories.radio_map("alive")))
    assert ack.kind == "radiomaps"
    handled = stats.written + stats.duplicates  # (an earlier check stored step 99 once)
    codec.put(session, keys.uav_telemetry(UAV), factories.telemetry(99, uav_id=UAV))
    assert wait_until(lambda: stats.written + stats.duplicates > handled)
    request_ = QUERIED[keys.xapp_action()]
    reply = request(session, keys.xapp_action(), ActionReply, request_, timeout_s=10)
    assert reply.model_id == everything.seeded.base_model_id
    with httpx.Client(base_url=everything.rapp_url, timeout=30) as http:
        assert http.get("/health").status_code == 200
        assert UAV in http.get("/v1/uavs").json()["uavs"]
    statuses = collect(session, keys.uav_mission_status(UAV), MissionStatus)
    mission_id = f"alive-{len(statuses)}-{id(statuses)}"
    lost = Mission(mission_id=mission_id, uav_id=UAV, scenario="nowhere", base_model_id="none")
    codec.put(session, keys.uav_mission(UAV), lost)
    assert wait_until(
        lambda: any(
            s.mission_id == mission_id and s.phase == MissionStatus.PHASE_FAILED for s in statuses
        )
    ), "the UAV agent did not take a valid mission"
