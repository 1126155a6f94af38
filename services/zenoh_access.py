"""Least privilege on the wire: one Zenoh user per role and the router's access control
(Zenoh 1.x ``access_control``), so a part may publish, declare and query only what its role
needs.

Roles: ``sdl``, ``rapp``, ``xapp``, one ``uav-{id}`` per UAV agent (``uav`` for agents
whose ids are not known ahead: :data:`ANY_UAV`), and ``operator`` (the launcher's own
session, ``uavoran watch``, a person's tools: it reads, it writes nothing).
What each may send into the router (its *ingress*) is :func:`ingress_rules`; what the router
sends to any of them (its *egress*) is not restricted, since a part receives only what it
subscribed to, queried, or declared a queryable for, and those are ingress rules. Everything
else is denied (``default_permission: deny``), every message kind included.

In words (the full matrix is :func:`matrix`, the table in RELIABILITY.md):

- a UAV publishes only its own telemetry, statuses and results (and their caches), holds
  (and asks for: its health check) only its own liveliness token, subscribes only to its
  own missions, queries only the SDL's models, scenarios, radio maps and its own uploads'
  kinds, and the xApp's actions;
- only the SDL announces models (``oran/v1/registry/events``) and answers ``oran/v1/sdl/**``;
- only the rApp publishes missions and their cancels (``oran/v1/uav/*/mission``,
  ``.../mission/cancel``);
- only the xApp answers ``oran/v1/xapp/action``.
"""

from __future__ import annotations

import secrets
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import zenoh

from uavoran.wire import keys

MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
"""Zenoh 1.x's message kinds an access-control rule names."""
ADVANCED = "@adv/**"
"""What Zenoh's advanced publishers and subscribers keep under a key (their cache's
queryable, heartbeat, liveliness tokens): a verbatim chunk no wildcard matches, so each key
names it."""
OPERATOR = "operator"
"""The read-only role's user name."""
ANY_UAV = "uav"
"""The role of UAV agents whose ids are not known ahead (``docker compose --scale``: ids from
container ids): the UAV rights on every UAV's keys, so one such agent can publish as another.
``uavoran up`` gives each agent its own ``uav-{id}`` role instead."""
SERVICES = ("sdl", "rapp", "xapp")
"""The roles of the three services (their user names)."""


def _with_cache(*key_exprs: str) -> list[str]:
    """Each key and its advanced publisher's or subscriber's keys."""
    return [k for key in key_exprs for k in (key, f"{key}/{ADVANCED}")]


@dataclass(frozen=True)
class Grant:
    """Message kinds a role may send into the router on some key expressions."""

    messages: tuple[str, ...]
    key_exprs: tuple[str, ...]


def _publisher(*key_exprs: str) -> list[Grant]:
    """What an advanced publisher on these keys sends: samples (and heartbeats under its
    keys), and under its keys only its liveliness token, its cache's queryable and replies."""
    cache = tuple(f"{key}/{ADVANCED}" for key in key_exprs)
    return [
        Grant(("put",), tuple(_with_cache(*key_exprs))),
        Grant(("liveliness_token", "declare_queryable", "reply"), cache),
    ]


def _subscriber(*key_exprs: str) -> list[Grant]:
    """What an advanced subscriber of these keys sends: its subscriptions (samples and
    heartbeats), and under the publishers' keys their detection and history queries."""
    cache = tuple(f"{key}/{ADVANCED}" for key in key_exprs)
    return [
        Grant(("declare_subscriber",), tuple(_with_cache(*key_exprs))),
        Grant(("declare_liveliness_subscriber", "liveliness_query", "query"), cache),
    ]


_SDL_READS = (
    f"{keys.ROOT}/sdl/models/**",
    f"{keys.ROOT}/sdl/scenarios/**",
    f"{keys.ROOT}/sdl/radiomaps/**",
    f"{keys.ROOT}/sdl/fused/**",
)
_SDL_TELEMETRY = f"{keys.ROOT}/sdl/telemetry/**"
"""The stored telemetry: what a viewer whose link was down asks for."""
_SDL_MEASURED = f"{keys.ROOT}/sdl/measured/**"
"""What flights measured: the twin's input, which an operator reads."""


def grants(role: str) -> list[Grant]:
    """What ``role`` (``sdl``, ``rapp``, ``xapp``, ``operator``, ``uav`` or ``uav-{id}``)
    may send."""
    any_uav = keys.ANY
    if role == "sdl":
        return [
            *_publisher(keys.registry_events()),
            Grant(("declare_queryable", "reply"), (f"{keys.ROOT}/sdl/**",)),
            *_subscriber(
                keys.uav_telemetry(any_uav),
                keys.uav_mission(any_uav),
                keys.uav_mission_result(any_uav),
            ),
        ]
    if role == "rapp":
        return [
            *_publisher(keys.uav_mission(any_uav), keys.uav_mission_cancel(any_uav)),
            *_subscriber(
                keys.uav_mission_status(any_uav),
                keys.uav_mission_result(any_uav),
                keys.uav_telemetry(any_uav),
            ),
            Grant(
                ("declare_liveliness_subscriber", "liveliness_query"), (keys.uav_alive(any_uav),)
            ),
            Grant(("query",), (f"{keys.ROOT}/sdl/**",)),
        ]
    if role == "xapp":
        return [
            Grant(("declare_queryable", "reply"), (keys.xapp_action(),)),
            *_subscriber(keys.registry_events()),
            Grant(("query",), _SDL_READS),
        ]
    if role == OPERATOR:
        return [
            Grant(
                ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"),
                (f"{keys.ROOT}/**",),
            ),
            Grant(("query",), (*_SDL_READS, _SDL_TELEMETRY, _SDL_MEASURED)),
        ]
    uav_id = uav_of(role)
    uploads = (
        keys.UploadKind.MODELS,
        keys.UploadKind.TRAININGS,
        keys.UploadKind.MISSION_RESULTS,
        keys.UploadKind.TELEMETRY,
    )
    return [
        *_publisher(
            keys.uav_telemetry(uav_id),
            keys.uav_mission_status(uav_id),
            keys.uav_mission_result(uav_id),
        ),
        Grant(("liveliness_token", "liveliness_query"), (keys.uav_alive(uav_id),)),
        *_subscriber(keys.uav_mission(uav_id), keys.uav_mission_cancel(uav_id)),
        Grant(
            ("query",),
            (*_SDL_READS, *(keys.sdl_upload(k) for k in uploads), keys.xapp_action()),
        ),
    ]


def uav_of(role: str) -> str:
    """The UAV id of a ``uav-{id}`` role, ``*`` for :data:`ANY_UAV`; ValueError for a name
    that is no role."""
    if role == ANY_UAV:
        return keys.ANY
    if not role.startswith("uav-"):
        raise ValueError(
            f"{role!r} is not a role: sdl, rapp, xapp, {OPERATOR}, {ANY_UAV} or uav-<id>"
        )
    return keys.chunk(role, "uav id")


def service_roles(uav_ids: Iterable[str]) -> list[str]:
    """The roles of a system's parts: the three services and one per UAV agent."""
    return [*SERVICES, *(uav_of(u) for u in uav_ids)]


def access_control(users: dict[str, str]) -> dict[str, Any]:
    """The router's ``access_control`` section for ``users`` (role -> the user name it logs
    in with): deny by default, each role's grants on its ingress, every egress allowed."""
    rules: list[dict[str, Any]] = [
        {
            "id": "egress",
            "permission": "allow",
            "flows": ["egress"],
            "messages": list(MESSAGES),
            "key_exprs": [f"{keys.ROOT}/**", *_advanced_keys()],
        }
    ]
    subjects, policies = [], []
    for role, user in users.items():
        ids = []
        for i, grant in enumerate(grants(role)):
            ids.append(f"{role}-{i}")
            rules.append(
                {
                    "id": ids[-1],
                    "permission": "allow",
                    "flows": ["ingress"],
                    "messages": list(grant.messages),
                    "key_exprs": list(grant.key_exprs),
                }
            )
        subjects.append({"id": role, "usernames": [user]})
        policies.append({"id": role, "rules": ["egress", *ids], "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def allowed(role: str, message: str, key_expr: str) -> bool:
    """Whether ``role`` may send ``message`` (a kind of :data:`MESSAGES`) on ``key_expr``."""
    key = zenoh.KeyExpr(key_expr)
    return any(
        message in grant.messages and any(zenoh.KeyExpr(k).includes(key) for k in grant.key_exprs)
        for grant in grants(role)
    )


def _advanced_keys() -> list[str]:
    any_uav = keys.ANY
    return [
        f"{key}/{ADVANCED}"
        for key in (
            keys.uav_telemetry(any_uav),
            keys.uav_mission(any_uav),
            keys.uav_mission_cancel(any_uav),
            keys.uav_mission_status(any_uav),
            keys.uav_mission_result(any_uav),
            keys.registry_events(),
        )
    ]


def new_passwords(users: Iterable[str]) -> dict[str, str]:
    """A random password (32 bytes, URL-safe base64) for each user."""
    return {user: secrets.token_urlsafe(32) for user in users}


def dictionary(passwords: dict[str, str]) -> str:
    """The router's user/password dictionary file (``user:password`` lines)."""
    return "".join(f"{user}:{password}\n" for user, password in passwords.items())
