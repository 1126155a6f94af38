"""The whole system on one machine, no Docker: an embedded Zenoh router in this process and
every service as a child process (``python -m services.<service>``), configured through
``UAVORAN_*`` variables, started in dependency order, logs prefixed with the part's name,
stopped together.

Zenoh user/password authentication is on when ``UAVORAN_ZENOH_USER`` and
``UAVORAN_ZENOH_PASSWORD`` are set: the embedded router accepts that user only (from
``UAVORAN_ZENOH_AUTH_DICTIONARY_FILE``, else a dictionary written into the data directory) and
every part connects with it. Unset (the default), the router is open to any local client.

A part that dies while the system runs is restarted with back-off (1, 2, 4 ... 30 s, as
compose's ``restart: unless-stopped`` does), and logged; one that dies
:data:`MAX_DEATHS_PER_MINUTE` times within a minute stops the system with the reason
(:meth:`System.supervise`).

This is the one module that knows every service (docs/services.md): it reads the union of
their settings (:class:`SystemSettings`).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from pydantic import SecretStr

from services import zenoh_access
from services.healthcheck import url_healthy
from services.near_rt_ric.settings import XappSettings
from services.non_rt_ric.settings import RappSettings
from services.runtime import LIFELINE_ENV, api_token
from services.settings import default_data_dir
from services.shared_data_layer.settings import SdlSettings
from services.uav_oru.settings import UavSettings
from uavoran.errors import UserError
from uavoran.wire import keys
from uavoran.wire.query import sdl_answers
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

log = logging.getLogger("uavoran.up")

ZENOH_USERS_FILE = "zenoh_users"
ZENOH_ACCESS_FILE = "zenoh_access.json5"
"""The embedded router's user/password dictionary, in the data directory (owner-only)."""


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_in_use(port: int) -> bool:
    """Whether something already listens on (or is bound to) TCP ``port`` of 127.0.0.1. A
    port whose last connections only linger in TIME_WAIT (a part just stopped) is free: the
    check binds with ``SO_REUSEADDR``, as the servers it stands for (uvicorn, Zenoh) do."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
        return False


PORT_SOURCES = {
    "zenoh_port": "--zenoh-port",
    "rapp_port": "--rapp-port / UAVORAN_RAPP_PORT",
    "xapp_port": "--xapp-port / UAVORAN_XAPP_PORT",
    "sdl_port": "--sdl-port / UAVORAN_SDL_PORT",
}
"""Where each of :class:`SystemConfig`'s ports is set, for error messages."""

RESTART_BACKOFF_S = (1.0, 2.0, 4.0, 8.0, 16.0, 30.0)
"""Wait before restarting a part that died, by how often it died in the last minute."""
MAX_DEATHS_PER_MINUTE = 5
"""A part that dies this often within 60 s stops the system instead of restarting."""


class SystemSettings(SdlSettings, RappSettings, XappSettings, UavSettings):
    """Every ``UAVORAN_*`` variable a part of the system reads: the union of the SDL's, the
    rApp's, the xApp's and the UAV agent's settings (what ``uavoran up`` takes from the
    environment, and checks before anything starts)."""


def _owner_only(path: Path, text: str) -> Path:
    """Write ``text`` to ``path``, readable by its owner only; returns ``path``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.fchmod(fd, 0o600)  # (a file left by an earlier run keeps its mode otherwise)
    with os.fdopen(fd, "w") as file:
        file.write(text)
    return path


def zenoh_credentials(settings: ZenohSettings) -> tuple[str, SecretStr] | None:
    """The Zenoh user and password every part connects with (UAVORAN_ZENOH_USER and
    UAVORAN_ZENOH_PASSWORD); ``None``: no authentication. Half a configuration (one of the two,
    or a dictionary file without them) is a :class:`UserError`: the parts could not connect."""
    user, password = settings.zenoh_user, settings.zenoh_password
    if user is not None and password is not None:
        return user, password
    if user is not None or password is not None or settings.zenoh_auth_dictionary_file:
        raise UserError(
            "Zenoh authentication needs both UAVORAN_ZENOH_USER and UAVORAN_ZENOH_PASSWORD"
        )
    return None


@dataclass
class SystemConfig:
    """What ``uavoran up`` starts and where.

    Attributes:
        uavs: number of UAV agents (``uav-1`` ... ``uav-N``).
        data_dir: the SDL's SQLite database and every service's files.
        database_url: the SDL's database; empty: SQLite in ``data_dir``.
        zenoh_port, rapp_port, xapp_port, sdl_port: TCP ports on 127.0.0.1 (0: a free one).
        bootstrap: let the rApp give an empty registry its root model.
        bootstrap_root: that root: ``generalist`` (the shipped planning generalist,
            registered) or ``base`` (trained from scratch).
        bootstrap_episodes: a ``base`` root's training budget [episodes].
        extra_env: more environment variables for every service.
    """

    uavs: int = 1
    data_dir: Path = field(default_factory=default_data_dir)
    database_url: str = ""
    zenoh_port: int = 7447
    rapp_port: int = 8000
    xapp_port: int = 8001
    sdl_port: int = 8002
    bootstrap: bool = True
    bootstrap_root: str = "generalist"
    bootstrap_episodes: int = 1200
    extra_env: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_settings(cls, settings: SystemSettings, **overrides: object) -> SystemConfig:
        """The config the ``UAVORAN_*`` environment describes (``settings``): data directory,
        database, REST ports and the rApp's bootstrap; ``overrides`` (command-line options)
        win. The Zenoh port is the launcher's own (``--zenoh-port``)."""
        from_env = {
            "data_dir": settings.data_dir,
            "database_url": settings.database_url if settings.database_url_given else "",
            "rapp_port": settings.rapp_port,
            "xapp_port": settings.xapp_port,
            "sdl_port": settings.sdl_port,
            "bootstrap": settings.rapp_bootstrap,
            "bootstrap_root": settings.rapp_bootstrap_root,
            "bootstrap_episodes": settings.rapp_bootstrap_episodes,
        }
        return cls(**{**from_env, **overrides})  # type: ignore[arg-type]

    def check_ports(self) -> None:
        """One-line :class:`UserError` for a port given twice or already in use, before
        anything starts (port 0 is always fine: a free one is picked)."""
        seen: dict[int, str] = {}
        for name, source in PORT_SOURCES.items():
            port = getattr(self, name)
            if not 0 <= port <= 65535:
                raise UserError(f"port {port} ({source}) is not a TCP port (0-65535)")
            if port == 0:
                continue
            if port in seen:
                raise UserError(f"port {port} is given twice: {seen[port]} and {source}")
            seen[port] = source
            if port_in_use(port):
                raise UserError(
                    f"port {port} ({source}) is already in use on 127.0.0.1: stop what holds "
                    "it, or choose another port (0 picks a free one)"
                )

    def resolved(self) -> SystemConfig:
        """A copy with every port 0 replaced by a free port."""
        ports = {
            name: getattr(self, name) or free_port()
            for name in ("zenoh_port", "rapp_port", "xapp_port", "sdl_port")
        }
        return SystemConfig(**{**self.__dict__, **ports})


class Interrupted(KeyboardInterrupt):
    """A stop asked for while the system started (the command ends ``stopped``, status 130)."""


class Part:
    """One child process with its output relayed line by line as ``[name] line``; given
    ``lifeline_fd``, the read end of the launcher's lifeline pipe, it stops when the launcher
    dies (:func:`services.runtime.watch_lifeline`)."""

    def __init__(
        self,
        name: str,
        module: str,
        env: dict[str, str],
        out: Callable[[str], None],
        lifeline_fd: int | None = None,
    ):
        self.name, self.module, self.env, self._out = name, module, env, out
        self._lifeline = lifeline_fd
        self.deaths: list[float] = []
        """When (``time.monotonic()``) the supervisor found this part dead."""
        self.restart_at: float | None = None
        """When the supervisor restarts it (None: it is not waiting for a restart)."""
        self._spawn()

    def _spawn(self) -> None:
        lifeline = () if self._lifeline is None else (self._lifeline,)
        self.process = subprocess.Popen(
            [sys.executable, "-m", self.module],
            env={**self.env, LIFELINE_ENV: str(self._lifeline)} if lifeline else self.env,
            pass_fds=lifeline,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self._relay = threading.Thread(target=self._pump, args=(self._out,), daemon=True)
        self._relay.start()

    def kill(self) -> None:
        """SIGKILL: the part dies at once, as in a crash (for fault tests)."""
        self.process.kill()
        self.process.wait()
        self._relay.join(1.0)

    def restart(self) -> None:
        """Start the same command again, with the same environment (after it died)."""
        if self.alive:
            raise RuntimeError(f"{self.name} is still running")
        self._spawn()

    def _pump(self, out: Callable[[str], None]) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            out(f"[{self.name}] {line.rstrip()}")

    @property
    def alive(self) -> bool:
        """Whether the process still runs."""
        return self.process.poll() is None

    def stop(self, timeout_s: float) -> None:
        """SIGTERM, then SIGKILL after ``timeout_s`` [s]."""
        if self.alive:
            self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            log.warning("%s did not stop in %.0f s: killed", self.name, timeout_s)
            self.process.kill()
            self.process.wait()
        self._relay.join(1.0)


class System:
    """Router + SDL + xApp + rApp + UAV agents.

    Args:
        config: what to start; ports 0 are resolved to free ones.
        out: where the parts' log lines go (default: stderr).
        stop: set when the user asks to stop (Ctrl-C, SIGTERM): a start in progress ends
            with :class:`Interrupted`, not with the parts that exited on the same signal.
    """

    def __init__(
        self,
        config: SystemConfig,
        out: Callable[[str], None] | None = None,
        stop: threading.Event | None = None,
    ) -> None:
        config.check_ports()
        self._stop_asked = stop
        self.config = config.resolved()
        self._out = out or (lambda line: print(line, file=sys.stderr, flush=True))
        self.parts: list[Part] = []
        self._router: zenoh.Session | None = None
        self.session: zenoh.Session | None = None
        """A client session of the router, for the launcher's own queries."""
        self.api_token = ""
        """The rApp's REST bearer token (known once the rApp is up)."""
        self._zenoh = ZenohSettings()
        """The UAVORAN_ZENOH_* environment (user/password authentication)."""
        self._lifeline: tuple[int, int] | None = None
        """The lifeline pipe (read end, write end): every part holds the read end, only this
        process the write end, so every part stops when this process dies, however."""
        self._credentials = zenoh_credentials(self._zenoh)
        self._passwords: dict[str, str] = {}
        """Each part's Zenoh password (role -> password), new at each start; empty: the
        parts share the operator's credentials (no authentication, or a dictionary of the
        operator's own)."""

    @property
    def zenoh_user(self) -> str | None:
        """The Zenoh user every part connects as; ``None``: no authentication."""
        return self._credentials[0] if self._credentials else None

    @property
    def zenoh_endpoint(self) -> str:
        """``tcp/127.0.0.1:<port>`` of the embedded router."""
        return f"tcp/127.0.0.1:{self.config.zenoh_port}"

    @property
    def rapp_url(self) -> str:
        """Base URL of the rApp's REST API."""
        return f"http://127.0.0.1:{self.config.rapp_port}"

    @property
    def xapp_url(self) -> str:
        """Base URL of the xApp's REST API."""
        return f"http://127.0.0.1:{self.config.xapp_port}"

    @property
    def sdl_url(self) -> str:
        """Base URL of the SDL's read-only REST API."""
        return f"http://127.0.0.1:{self.config.sdl_port}"

    @property
    def auth_headers(self) -> dict[str, str]:
        """``Authorization: Bearer <token>`` for the rApp's mutating endpoints."""
        return {"Authorization": f"Bearer {self.api_token}"}

    def settings(self) -> ZenohSettings:
        """Client settings of the embedded router (what the launcher's session uses)."""
        user, password = self._credentials or (None, None)
        return ZenohSettings(
            zenoh_mode="client",
            zenoh_connect=[self.zenoh_endpoint],
            zenoh_user=user,
            zenoh_password=password,
        )

    def _credentials_env(self, role: str) -> dict[str, str]:
        """UAVORAN_ZENOH_USER and UAVORAN_ZENOH_PASSWORD of the part ``role`` (its own, or the
        operator's when the parts share them; none without auth)."""
        if role in self._passwords:
            return {"UAVORAN_ZENOH_USER": role, "UAVORAN_ZENOH_PASSWORD": self._passwords[role]}
        if self._credentials is None:
            return {}
        user, password = self._credentials
        return {"UAVORAN_ZENOH_USER": user, "UAVORAN_ZENOH_PASSWORD": password.get_secret_value()}

    def _auth_files(self) -> tuple[Path | None, Path | None]:
        """The router's user/password dictionary and access-control config. With
        UAVORAN_ZENOH_AUTH_DICTIONARY_FILE: that file, no access control (every part logs in
        as the operator). Else the operator (UAVORAN_ZENOH_USER) and one user per part with
        a new random password, written owner-only into the data directory, and the
        least-privilege rules of :mod:`services.zenoh_access`. ``(None, None)``: no
        authentication."""
        if self._credentials is None:
            return None, None
        if self._zenoh.zenoh_auth_dictionary_file is not None:
            return self._zenoh.zenoh_auth_dictionary_file, None
        user, password = self._credentials
        uav_ids = [f"uav-{i}" for i in range(1, self.config.uavs + 1)]
        if not self._passwords:
            self._passwords = zenoh_access.new_passwords(zenoh_access.service_roles(uav_ids))
        if user in self._passwords:
            raise UserError(
                f"UAVORAN_ZENOH_USER {user!r} is the name of a part's own user: choose another"
            )
        users = {zenoh_access.OPERATOR: user, **{role: role for role in self._passwords}}
        dictionary = zenoh_access.dictionary({user: password.get_secret_value(), **self._passwords})
        config = json.dumps({"access_control": zenoh_access.access_control(users)}, indent=2)
        return (
            _owner_only(self.config.data_dir / ZENOH_USERS_FILE, dictionary),
            _owner_only(self.config.data_dir / ZENOH_ACCESS_FILE, config),
        )

    def _env(self, role: str, **more: str) -> dict[str, str]:
        c = self.config
        env = {
            **os.environ,
            "PYTHONUNBUFFERED": "1",
            "UAVORAN_ZENOH_MODE": "client",
            "UAVORAN_ZENOH_CONNECT": self.zenoh_endpoint,
            **self._credentials_env(role),
            "UAVORAN_DATA_DIR": str(c.data_dir),
            "UAVORAN_SDL_PORT": str(c.sdl_port),
            "UAVORAN_RAPP_PORT": str(c.rapp_port),
            "UAVORAN_XAPP_PORT": str(c.xapp_port),
            "UAVORAN_RAPP_BOOTSTRAP": str(c.bootstrap).lower(),
            "UAVORAN_RAPP_BOOTSTRAP_ROOT": c.bootstrap_root,
            "UAVORAN_RAPP_BOOTSTRAP_EPISODES": str(c.bootstrap_episodes),
            **c.extra_env,
            **more,
        }
        if c.database_url:
            env["UAVORAN_DATABASE_URL"] = c.database_url
        return env

    def start(self, timeout_s: float = 120.0) -> System:
        """Start every part in dependency order, each ready before the next; returns self.
        A part that fails to come up stops the whole system with a :class:`UserError`."""
        try:
            self._start(timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def _start(self, timeout_s: float) -> None:
        self.config.data_dir.mkdir(parents=True, exist_ok=True)
        self._open_router()
        self.session = open_session(self.settings())
        self._launch("sdl", "services.shared_data_layer")
        self._wait("sdl", self._sdl_answers, timeout_s)
        self._launch("xapp", "services.near_rt_ric")
        self._wait("xapp", lambda: url_healthy(self.xapp_url), timeout_s)
        self._launch("rapp", "services.non_rt_ric")
        self._wait("rapp", lambda: url_healthy(self.rapp_url), timeout_s)
        self.api_token = (
            self.config.extra_env.get("UAVORAN_API_TOKEN")
            or api_token(RappSettings(data_dir=self.config.data_dir))
            or ""
        )
        for i in range(1, self.config.uavs + 1):
            self._launch(f"uav-{i}", "services.uav_oru", UAVORAN_UAV_ID=f"uav-{i}")
        self._wait("uavs", lambda: len(self.alive_uavs()) == self.config.uavs, timeout_s)
        log.info(
            "system up: rApp %s (docs %s/docs), xApp %s, SDL %s, Zenoh %s, %d UAV(s), data in %s",
            self.rapp_url,
            self.rapp_url,
            self.xapp_url,
            self.sdl_url,
            self.zenoh_endpoint,
            self.config.uavs,
            self.config.data_dir,
        )

    def _open_router(self) -> None:
        dictionary, access = self._auth_files()
        router_settings = ZenohSettings(
            zenoh_mode="router",
            zenoh_listen=[self.zenoh_endpoint],
            zenoh_auth_dictionary_file=dictionary,
            zenoh_config_file=access,
        )
        self._router = open_session(router_settings)
        if dictionary is None:
            how = "open"
        elif access is None:
            how = f"user/password authentication, every part as {self.zenoh_user}"
        else:
            how = (
                f"user/password authentication, one user per part, access control "
                f"({access}); operator {self.zenoh_user}"
            )
        log.info("Zenoh router listening on %s (%s)", self.zenoh_endpoint, how)

    def restart_router(self, down_s: float = 1.0) -> None:
        """Close the embedded router, wait ``down_s`` [s], open it again on the same endpoint
        (a fault test: every service's client session must reconnect by itself)."""
        if self._router is not None:
            self._router.close()
            log.warning("Zenoh router closed")
        time.sleep(down_s)
        self._open_router()

    def _launch(self, name: str, module: str, **env: str) -> None:
        if self._lifeline is None:
            self._lifeline = os.pipe()  # neither end inherited but where passed
        self.parts.append(Part(name, module, self._env(name, **env), self._out, self._lifeline[0]))

    def _wait(self, what: str, ready: Callable[[], bool], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not ready():
            if self._stop_asked is not None and self._stop_asked.is_set():
                raise Interrupted(f"stopped while {what} started")
            dead = [p.name for p in self.parts if not p.alive]
            if dead:
                raise UserError(f"{', '.join(dead)} exited while starting (see its log above)")
            if time.monotonic() > deadline:
                raise UserError(f"{what} not ready after {timeout_s:.0f} s")
            time.sleep(0.1)

    def _sdl_answers(self) -> bool:
        assert self.session is not None
        return sdl_answers(self.session)

    def alive_uavs(self) -> list[str]:
        """Ids of the UAV agents whose liveliness token is up."""
        assert self.session is not None
        replies = self.session.liveliness().get(keys.uav_alive(keys.ANY), timeout=1.0)
        return sorted(keys.uav_id_of(r.ok.key_expr) for r in replies if r.ok is not None)

    def supervise(self, now: float | None = None) -> list[str]:
        """Restart the parts that died, with back-off (:data:`RESTART_BACKOFF_S`); call it
        every second or so. Returns the names restarted by this call. A part found dead
        :data:`MAX_DEATHS_PER_MINUTE` times within 60 s raises :class:`UserError` naming it
        (the caller stops the system)."""
        now = time.monotonic() if now is None else now
        restarted = []
        for part in self.parts:
            if part.alive:
                continue
            if part.restart_at is None:
                part.deaths = [t for t in part.deaths if now - t < 60.0] + [now]
                code = part.process.returncode
                if len(part.deaths) >= MAX_DEATHS_PER_MINUTE:
                    raise UserError(
                        f"{part.name} died {len(part.deaths)} times within a minute (last exit "
                        f"code {code}, see its log above); stopping the system"
                    )
                wait_s = RESTART_BACKOFF_S[min(len(part.deaths), len(RESTART_BACKOFF_S)) - 1]
                part.restart_at = now + wait_s
                log.warning(
                    "%s exited (code %s): restarting in %.0f s (%d death(s) in the last minute)",
                    part.name,
                    code,
                    wait_s,
                    len(part.deaths),
                )
            elif now >= part.restart_at:
                part.restart_at = None
                part.restart()
                restarted.append(part.name)
                log.warning("%s restarted", part.name)
        return restarted

    def part(self, name: str) -> Part:
        """The part called ``name`` (``sdl``, ``xapp``, ``rapp``, ``uav-1``...)."""
        return next(p for p in self.parts if p.name == name)

    def dead_parts(self) -> list[str]:
        """Names of the parts that have exited."""
        return [p.name for p in self.parts if not p.alive]

    def stop(self, timeout_s: float = 20.0) -> None:
        """Stop the UAVs, then the RICs, then the SDL (reverse order), then the router."""
        for part in reversed(self.parts):
            part.stop(timeout_s)
        self.parts = []
        for session in (self.session, self._router):
            if session is not None:
                session.close()
        self.session = self._router = None
        if self._lifeline is not None:
            for fd in self._lifeline:
                os.close(fd)
            self._lifeline = None
        log.info("system stopped")

    def __enter__(self) -> System:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()
