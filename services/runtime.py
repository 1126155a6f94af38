"""What every service process needs, written once: logging, a REST server on a thread, and
running a service until SIGINT/SIGTERM. Not a service itself: services import it, and it
imports none of them."""

from __future__ import annotations

import logging
import os
import secrets
import signal
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, ExitStack, contextmanager
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol, Self, TypeVar, overload
from urllib.parse import quote

import uvicorn
from fastapi import FastAPI
from pydantic import SecretStr

LOG_FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"
log = logging.getLogger(__name__)


def setup_logging(level: str | None = None) -> None:
    """One logging setup for every process: level from ``level`` or ``UAVORAN_LOG_LEVEL``
    (default INFO), timestamps, the logger's name; noisy libraries held at WARNING."""
    logging.basicConfig(
        level=(level or os.environ.get("UAVORAN_LOG_LEVEL", "INFO")).upper(),
        format=LOG_FORMAT,
    )
    for noisy in ("uvicorn.access", "zenoh", "httpx", "alembic"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


API_TOKEN_FILE = "api_token"
"""File in the data directory holding the generated REST bearer token (mode 0600)."""


class TokenSettings(Protocol):
    """Where the rApp's bearer token comes from (its settings have both)."""

    api_token: SecretStr | None
    """UAVORAN_API_TOKEN."""
    data_dir: Path
    """UAVORAN_DATA_DIR, where a generated token is kept."""


@overload
def api_token(settings: TokenSettings, *, create: Literal[True]) -> str: ...
@overload
def api_token(settings: TokenSettings, *, create: bool = False) -> str | None: ...
def api_token(settings: TokenSettings, *, create: bool = False) -> str | None:
    """The REST bearer token: ``UAVORAN_API_TOKEN`` if set, else the one kept in
    ``{data_dir}/api_token``; with ``create``, a new random one is written there (readable by
    its owner only) when there is none. None when there is none and ``create`` is false."""
    if settings.api_token is not None and settings.api_token.get_secret_value():
        return settings.api_token.get_secret_value()  # (an empty value counts as unset)
    path = settings.data_dir / API_TOKEN_FILE
    if path.is_file():
        return path.read_text().strip()
    if not create:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    return token


def attachment(filename: str) -> str:
    """A ``Content-Disposition`` value offering ``filename`` for download, valid for any
    name: an ASCII fallback (``_`` for anything else, quotes included) and the exact name
    percent-encoded as UTF-8 (RFC 6266); an HTTP header cannot carry other characters."""
    fallback = "".join(_ascii_or_underscore(c) for c in filename)
    return f"attachment; filename=\"{fallback}\"; filename*=UTF-8''{quote(filename, safe='')}"


def _ascii_or_underscore(c: str) -> str:
    return c if c.isascii() and c.isprintable() and c not in '"\\' else "_"


class RestServer:
    """A FastAPI app served by uvicorn on a background thread.

    Args:
        app: the application.
        host: interface to bind.
        port: TCP port; 0 picks a free one (:attr:`port` tells which).
        name: thread name and log label.
    """

    def __init__(self, app: FastAPI, host: str, port: int, name: str) -> None:
        config = uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="auto")
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name=name, daemon=True)
        self._host, self._requested_port, self._name = host, port, name

    @property
    def port(self) -> int:
        """The port the server listens on."""
        if not self._server.started or not self._server.servers:
            raise RuntimeError(f"{self._name} is not serving")
        return self._server.servers[0].sockets[0].getsockname()[1]

    @property
    def url(self) -> str:
        """``http://host:port`` of the server."""
        return f"http://{self._host}:{self.port}"

    def start(self) -> RestServer:
        """Serve, returning once the socket is bound; RuntimeError if uvicorn gave up."""
        self._thread.start()
        while not self._server.started:
            if not self._thread.is_alive():
                raise RuntimeError(
                    f"{self._name} could not start on {self._host}:{self._requested_port}"
                )
            self._thread.join(0.01)
        return self

    def stop(self) -> None:
        """Finish the requests in flight and stop."""
        if self._thread.is_alive():
            self._server.should_exit = True
            self._thread.join()


@contextmanager
def stop_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (main thread only); the
    previous handlers come back after it."""
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run_until_signal(service: AbstractContextManager[object]) -> None:
    """Enter ``service`` (which starts it), wait for SIGINT/SIGTERM, exit it (which stops it)."""
    with stop_signals() as stop, service:
        stop.wait()


T = TypeVar("T")


class Service(ABC):
    """A part of the system: :meth:`start` opens what it needs, and releases it again if
    that fails half-way; :meth:`stop` releases everything (safe to call twice); ``with``
    starts and stops it.

    What :meth:`_start` opens it registers with :meth:`on_stop` (or :meth:`serve_rest` for
    the REST API), and :meth:`stop` releases it in the reverse order: no service writes
    its own ``stop``.
    """

    name: ClassVar[str] = "service"
    """Its short name (the REST thread's prefix)."""
    title: ClassVar[str] = "service"
    """What the log calls it."""
    _server: RestServer | None = None
    _stack: ExitStack | None = None

    @property
    def rest_port(self) -> int:
        """The port the REST API listens on (the actual one when the configured port is 0)."""
        if self._server is None:
            raise RuntimeError("the REST API is not serving")
        return self._server.port

    def start(self) -> Self:
        """Start serving; returns self. A failure on the way releases what was opened
        and propagates."""
        self._stack = ExitStack()
        try:
            self._start()
        except BaseException:
            self.stop()
            raise
        return self

    @abstractmethod
    def _start(self) -> None:
        """Open and declare everything, each with :meth:`on_stop` as it is opened."""

    def on_stop(self, release: Callable[..., Any], *args: Any) -> None:
        """Call ``release(*args)`` when the service stops (after what was registered later)."""
        if self._stack is None:
            raise RuntimeError(f"the {self.name} is not starting")
        self._stack.callback(release, *args)

    def opened(self, thing: T, release: Callable[[T], Any]) -> T:
        """``thing``, released by ``release(thing)`` when the service stops."""
        self.on_stop(release, thing)
        return thing

    def undeclare_on_stop(self, entities: list[Any]) -> None:
        """Undeclare these Zenoh entities (publishers, subscribers, queryables, tokens) when
        the service stops."""
        for entity in entities:
            self.on_stop(entity.undeclare)

    def serve_rest(self, app: FastAPI, host: str, port: int) -> RestServer:
        """Serve ``app`` on ``host:port`` (a thread) until the service stops."""
        self._server = RestServer(app, host, port, f"{self.name}-rest").start()
        self.on_stop(self._stop_rest)
        return self._server

    def _stop_rest(self) -> None:
        if self._server is not None:
            self._server.stop()
            self._server = None

    def stop(self) -> None:
        """Release what was opened, the last first (safe to call twice)."""
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()
            log.info("%s stopped", self.title)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()


LIFELINE_ENV = "UAVORAN_LIFELINE_FD"
"""The variable naming the read end of the launcher's lifeline pipe in a part's process."""
LIFELINE_GRACE_S = 20.0
"""How long a part whose launcher died may take to stop cleanly before it exits anyway [s]."""


def watch_lifeline() -> None:
    """Stop this process when the launcher that started it dies, however it dies (SIGKILL
    and the OOM killer included): the launcher holds the write end of a pipe whose read end
    this process inherited (:data:`LIFELINE_ENV`); when the launcher is gone, the read ends
    (EOF) and this process gets SIGTERM, then exits after :data:`LIFELINE_GRACE_S` if it has
    not stopped by then. Nothing without the variable (a part started by hand)."""
    fd = os.environ.get(LIFELINE_ENV)
    if not fd:
        return

    def wait() -> None:
        while os.read(int(fd), 1):  # the launcher never writes: only EOF comes
            pass
        log.warning("the launcher that started this part is gone: stopping")
        os.kill(os.getpid(), signal.SIGTERM)
        threading.Event().wait(LIFELINE_GRACE_S)
        os._exit(1)

    threading.Thread(target=wait, name="lifeline", daemon=True).start()


def serve(service: Service) -> int:
    """A service process's ``main``: logging from UAVORAN_LOG_LEVEL (default INFO), the
    launcher's lifeline watched (:func:`watch_lifeline`), then ``service`` until SIGINT or
    SIGTERM; exit status 0."""
    setup_logging()
    watch_lifeline()
    run_until_signal(service)
    return 0
