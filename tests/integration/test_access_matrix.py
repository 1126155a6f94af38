"""The access-control matrix, measured on a real router: for each role and each of the
system's keys, whether a put, a subscription, a query, a queryable and a liveliness token
get through is what :func:`services.zenoh_access.allowed` says, and what the table in
RELIABILITY.md says."""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import zenoh
from pydantic import SecretStr

from services import zenoh_access
from tests.support.loopback import free_endpoint
from uavoran.wire import keys
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

ROLES = ("sdl", "rapp", "xapp", "operator", "uav-1")
KEYS = (
    keys.uav_telemetry("uav-1"),
    keys.uav_telemetry("uav-2"),
    keys.uav_mission("uav-1"),
    keys.uav_mission_cancel("uav-1"),
    keys.uav_mission_status("uav-1"),
    keys.uav_mission_result("uav-1"),
    keys.uav_alive("uav-1"),
    keys.registry_events(),
    keys.sdl_model("m-1"),
    keys.sdl_upload(keys.UploadKind.MODELS),
    keys.sdl_upload(keys.UploadKind.TELEMETRY),
    keys.xapp_action(),
)
KINDS = ("put", "declare_subscriber", "query", "declare_queryable", "liveliness_token")
SETTLE_S = 0.4
"""Time for declarations to reach the router and samples their subscribers [s]."""
PROBE = "probe"


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory):
    """A router with the system's access control for ROLES, plus a probe user allowed
    everything (the other end of each check); yields (endpoint, passwords)."""
    directory = tmp_path_factory.mktemp("acl")
    passwords = zenoh_access.new_passwords([*ROLES, PROBE])
    config = zenoh_access.access_control({role: role for role in ROLES})
    config["rules"].append(
        {
            "id": PROBE,
            "permission": "allow",
            "messages": list(zenoh_access.MESSAGES),
            "key_exprs": [f"{keys.ROOT}/**"],
        }
    )
    config["subjects"].append({"id": PROBE, "usernames": [PROBE]})
    config["policies"].append({"id": PROBE, "rules": [PROBE], "subjects": [PROBE]})
    (directory / "users.txt").write_text(zenoh_access.dictionary(passwords))
    (directory / "acl.json5").write_text(json.dumps({"access_control": config}))
    endpoint = free_endpoint()
    session = open_session(
        ZenohSettings(
            zenoh_mode="router",
            zenoh_listen=[endpoint],
            zenoh_auth_dictionary_file=directory / "users.txt",
            zenoh_config_file=directory / "acl.json5",
        )
    )
    yield endpoint, passwords
    session.close()


def _login(endpoint: str, passwords: dict[str, str], user: str) -> zenoh.Session:
    return open_session(
        ZenohSettings(
            zenoh_connect=[endpoint], zenoh_user=user, zenoh_password=SecretStr(passwords[user])
        )
    )


def _received(sender: zenoh.Session, receiver: zenoh.Session) -> set[str]:
    got: set[str] = set()
    subscribers = [receiver.declare_subscriber(key, lambda s, k=key: got.add(k)) for key in KEYS]
    time.sleep(SETTLE_S)
    for key in KEYS:
        sender.put(key, b"x")
    time.sleep(SETTLE_S)
    for subscriber in subscribers:
        subscriber.undeclare()
    return got


def _answered(querier: zenoh.Session, answerer: zenoh.Session) -> set[str]:
    queryables = [
        answerer.declare_queryable(key, lambda q: q.reply(q.key_expr, b"y")) for key in KEYS
    ]
    time.sleep(SETTLE_S)
    pending = {key: querier.get(key, timeout=SETTLE_S * 2) for key in KEYS}
    got = {key for key, replies in pending.items() if any(r.ok is not None for r in replies)}
    for queryable in queryables:
        queryable.undeclare()
    return got


def _tokens(holder: zenoh.Session, seer: zenoh.Session) -> set[str]:
    tokens = [holder.liveliness().declare_token(key) for key in KEYS]
    time.sleep(SETTLE_S)
    pending = {key: seer.liveliness().get(key, timeout=SETTLE_S * 2) for key in KEYS}
    got = {key for key, replies in pending.items() if any(r.ok is not None for r in replies)}
    for token in tokens:
        token.undeclare()
    return got


CHECKS: dict[str, Callable[[zenoh.Session, zenoh.Session], set[str]]] = {
    "put": lambda role, probe: _received(role, probe),
    "declare_subscriber": lambda role, probe: _received(probe, role),
    "query": lambda role, probe: _answered(role, probe),
    "declare_queryable": lambda role, probe: _answered(probe, role),
    "liveliness_token": lambda role, probe: _tokens(role, probe),
}


def measured_matrix(endpoint: str, passwords: dict[str, str]) -> dict[tuple[str, str, str], bool]:
    """(role, kind, key) -> whether it got through the router."""
    matrix = {}
    with _login(endpoint, passwords, PROBE) as probe:
        for role in ROLES:
            with _login(endpoint, passwords, role) as session:
                for kind in KINDS:
                    through = CHECKS[kind](session, probe)
                    matrix.update({(role, kind, key): key in through for key in KEYS})
    return matrix


def documented_matrix() -> dict[tuple[str, str, str], bool]:
    """The table of RELIABILITY.md's "Access-control matrix": (role, kind, key) -> allowed."""
    text = (Path(__file__).parents[2] / "RELIABILITY.md").read_text()
    section = text.split("### Access-control matrix", 1)[1]
    rows = re.findall(r"^\| `([^`]+)` \| (\w+) \|(.*)\|$", section, re.MULTILINE)
    table = {}
    for key, kind, cells in rows:
        for role, cell in zip(ROLES, cells.split("|"), strict=True):
            table[(role, kind, key)] = cell.strip() == "allowed"
    return table


def test_the_router_lets_through_exactly_what_each_role_is_granted(router) -> None:
    endpoint, passwords = router
    measured = measured_matrix(endpoint, passwords)
    granted = {cell: zenoh_access.allowed(cell[0], cell[1], cell[2]) for cell in measured}
    wrong = {
        cell: (measured[cell], granted[cell])
        for cell in measured
        if measured[cell] != granted[cell]
    }
    assert not wrong, wrong  # (measured, granted)
    assert documented_matrix() == granted
    # the rules the issue names: a UAV forges nothing of another's, nor models, nor missions
    for kind, key in (
        ("put", keys.uav_telemetry("uav-2")),
        ("put", keys.registry_events()),
        ("put", keys.uav_mission("uav-1")),
    ):
        assert not measured[("uav-1", kind, key)]
    assert measured[("sdl", "put", keys.registry_events())]
    assert measured[("rapp", "put", keys.uav_mission("uav-1"))]
