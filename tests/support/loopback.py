"""Real Zenoh sessions on loopback for tests: a router on a free port, clients of it."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import zenoh
from google.protobuf.message import Message

from uavoran.wire.codec import decode
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

M = TypeVar("M", bound=Message)
S = TypeVar("S", bound=ZenohSettings)


def free_endpoint() -> str:
    """``tcp/127.0.0.1:<port>`` with a port free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def client_settings(
    endpoint: str,
    kind: type[S] = ZenohSettings,  # type: ignore[assignment]
    **overrides: Any,
) -> S:
    """Settings of class ``kind`` (a service's) of a client of the router at ``endpoint``
    (no multicast scouting); TypeError for an override ``kind`` has no field for (the
    settings would ignore it)."""
    unknown = set(overrides) - set(kind.model_fields)
    if unknown:
        raise TypeError(f"{kind.__name__} has no field {sorted(unknown)}")
    return kind(zenoh_mode="client", zenoh_connect=[endpoint], **overrides)


def sqlite_sdl_settings(endpoint: str, directory: Path) -> Any:
    """SDL settings of a client of the router at ``endpoint``, on a SQLite file in
    ``directory`` (also its data directory), writing telemetry every 50 ms."""
    from services.shared_data_layer.settings import SdlSettings

    return client_settings(
        endpoint,
        SdlSettings,
        database_url=f"sqlite:///{directory / 'sdl.sqlite3'}",
        data_dir=directory,
        telemetry_flush_interval_s=0.05,
    )


class RestartableRouter:
    """A Zenoh router on a fixed loopback endpoint that can be closed and opened again
    (``connect``: other routers it links to, as a remote site's router does)."""

    def __init__(self, connect: list[str] | None = None) -> None:
        self.endpoint = free_endpoint()
        self._connect = connect or []
        self._session: zenoh.Session | None = None

    def open(self) -> None:
        """Listen (again) on the endpoint."""
        self._session = open_session(
            ZenohSettings(
                zenoh_mode="router", zenoh_listen=[self.endpoint], zenoh_connect=self._connect
            )
        )

    def close(self) -> None:
        """Close the router: its clients lose their link until it opens again."""
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> RestartableRouter:
        self.open()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


@contextmanager
def zenoh_router(**overrides: Any) -> Iterator[tuple[zenoh.Session, str]]:
    """A router-mode session listening on a free loopback port, and its endpoint."""
    endpoint = free_endpoint()
    settings = ZenohSettings(zenoh_mode="router", zenoh_listen=[endpoint], **overrides)
    session = open_session(settings)
    try:
        yield session, endpoint
    finally:
        session.close()


def collect(session: zenoh.Session, key_expr: str, message_type: type[M]) -> list[M]:
    """Subscribe to ``key_expr``; the list every sample is decoded into, as it arrives."""
    received: list[M] = []
    session.declare_subscriber(
        key_expr, lambda s: received.append(decode(message_type, s.payload, s.encoding))
    )
    return received


def wait_until(predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Poll ``predicate`` every 10 ms until it holds or ``timeout_s`` [s] pass."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True
