"""Many sites on hosts of their own, measured: ``python benchmarks/sites.py [--sites 2]
[--uavs 2] [--cuts-s 20,90] [--calm-s 30] [--ray]`` (as root; prints JSON).

Each host is a Linux network namespace with its own address and network stack, linked by a
veth pair (a cable that :meth:`Topology.cut` pulls out):

- **central** (``10.250.0.2``, and ``10.250.{i}.1`` towards site ``i``): the Zenoh router
  every site connects to, the SDL (SQLite), the xApp and the rApp, and with ``--ray`` a Ray
  head with no CPUs of its own;
- **site i** (``10.250.{i}.2``): its own Zenoh router, connected to the central one, and
  ``--uavs`` UAV agents (``uav-s{i}-{j}``), clients of the site router; with ``--ray``,
  site 1 also runs a Ray worker that joins the head.

Every part is started with the project's own commands and settings, as the README's "Past one
machine" tells an operator (``uavoran serve router|sdl|xapp|rapp|uav`` with
``UAVORAN_ZENOH_MODE``/``_LISTEN``/``_CONNECT``, ``ray start --address``); this module only
makes the namespaces and links, and this process (the operator's desk, linked to central)
sends missions to the rApp's REST API. Every namespace, link and process it made is removed
at the end, a failure included; namespaces left by a run that was killed are removed by the
next.

What it measures:

- ``latency``: the xApp's action round trip [ms] (p50/p99), asked at ``--probe-hz`` for
  ``--probe-s`` by a probe process as a UAV asks (a planning model's state): ``idle``, before
  any mission, one host at a time: in the central host (a UAV on the xApp's own host, the
  one-host figure) and at each site (through the site router and the central one); and at the
  other sites just before each cut and while it lasts, the same probes (missions flying).
- missions flown back to back at every site for ``--calm-s``, then site 1's link cut for each
  of ``--cuts-s`` (mid-flight) with ``--calm-s`` of flying after each: every mission's end
  in the rApp, telemetry sent / stored / lost / duplicated per site (read from the SDL's
  database), the actions the cut site's UAVs chose by their local fallback while cut off,
  and whether the rApp and the SDL agree on every mission.
- ``--ray``: a quick transfer study (``uavoran experiment transfer --quick``, env2, scratch
  and planning, one seed) submitted from the central host with ``--address``: the worker at
  site 1 runs every task (the head has no CPUs), its task names found in that worker's logs,
  and every run's figures equal to the same study run locally with its own Ray (all but the
  seconds and the speed index, which the machine's load sets).
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from benchmarks.bench_soak import (
    FINAL_PHASES,
    Driver,
    Ledger,
    check_agreement,
    check_missions,
    check_telemetry,
    drain,
    observe_statuses,
    rapp_board,
    settle,
    telemetry_by_mission,
    wait_for,
)
from uavoran.jsonio import strict_json
from uavoran.speed import speed_index
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Telemetry

BIN = Path(sys.executable).parent
"""The project's virtual environment's scripts (``uavoran``, ``ray``)."""
NET = "10.250"
"""The hosts' addresses: ``10.250.0.0/30`` the desk's link to central, ``10.250.{i}.0/24`` site
``i``'s."""
ZENOH_PORT, RAPP_PORT, XAPP_PORT, SDL_PORT, RAY_PORT = 7447, 8000, 8001, 8002, 6379
"""Each host has its own ports: the defaults everywhere."""
LOCK = Path("/tmp/uavoran-sites.lock")
"""One topology at a time on a machine (they share the desk's routes)."""
NS_PATTERN = re.compile(r"^uo(\d+)-(c|s\d+)$")
"""Namespace names: ``uo{pid}-c`` (central), ``uo{pid}-s{i}`` (site i)."""


def ip(*args: str) -> None:
    """``ip ARGS``; a failure raises with iproute2's message."""
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


def remove_stale_namespaces() -> list[str]:
    """Delete the namespaces a killed run left (their owner pid is gone); their names."""
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    removed = []
    for line in listed.splitlines():
        name = line.split()[0] if line.split() else ""
        match = NS_PATTERN.match(name)
        if match and not Path(f"/proc/{match.group(1)}").exists():
            _kill_in_namespace(name)
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
            removed.append(name)
    return removed


def _kill_in_namespace(name: str) -> None:
    pids = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True).stdout
    for pid in pids.split():
        with contextlib.suppress(ProcessLookupError):
            os.kill(int(pid), signal.SIGKILL)


@dataclass
class Process:
    """A command running in a host, its output in ``log``."""

    name: str
    popen: subprocess.Popen
    log: Path
    stopped: bool = False
    """Whether :meth:`stop` ended it (its exit status is then not a death)."""

    @property
    def alive(self) -> bool:
        """Whether it still runs."""
        return self.popen.poll() is None

    def stop(self, timeout_s: float = 15.0) -> None:
        """SIGTERM to its process group, SIGKILL after ``timeout_s`` [s]."""
        self.stopped = self.stopped or self.alive  # (one that had died stays a death)
        for sig, wait_s in ((signal.SIGTERM, timeout_s), (signal.SIGKILL, 5.0)):
            if not self.alive:
                return
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.popen.wait(wait_s)


@dataclass
class Host:
    """A network namespace: its name, the address the others reach it at, its files."""

    ns: str
    address: str
    data_dir: Path
    processes: list[Process] = field(default_factory=list)

    def spawn(self, name: str, argv: list[str], env: dict[str, str]) -> Process:
        """``argv`` in this host, with ``env`` added to this process's environment."""
        log = self.data_dir / f"{name}.log"
        with log.open("ab") as out:
            popen = subprocess.Popen(
                ["ip", "netns", "exec", self.ns, *argv],
                env={**os.environ, "PYTHONUNBUFFERED": "1", **env},
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        process = Process(name, popen, log)
        self.processes.append(process)
        return process

    def run(self, argv: list[str], env: dict[str, str] | None = None, timeout_s: float = 600.0):
        """``argv`` in this host to its end; the completed process (output captured)."""
        return subprocess.run(
            ["ip", "netns", "exec", self.ns, *argv],
            env={**os.environ, **(env or {})},
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )


class Topology:
    """A central host and ``sites`` site hosts, each site linked to central, and the desk
    (this process's own namespace) linked to central; routed, so every host reaches every
    other through central while its links are up.

    Args:
        sites: site hosts (1..200).
        root: where each host's files (data, logs) go, a folder per host.
    """

    def __init__(self, sites: int, root: Path) -> None:
        if not 1 <= sites <= 200:
            raise ValueError(f"sites must be 1..200, not {sites}")
        self.tag = f"uo{os.getpid()}"
        self.central = self._host("c", f"{NET}.0.2", root)
        self.sites = [self._host(f"s{i}", f"{NET}.{i}.2", root) for i in range(1, sites + 1)]
        self._lock: IO[str] | None = None
        self._made: list[str] = []
        self._route = False

    def _host(self, suffix: str, address: str, root: Path) -> Host:
        folder = root / ("central" if suffix == "c" else f"site-{suffix[1:]}")
        folder.mkdir(parents=True, exist_ok=True)
        return Host(f"{self.tag}-{suffix}", address, folder)

    def __enter__(self) -> Topology:
        if os.geteuid() != 0:
            raise PermissionError("network namespaces need root")
        self._lock = LOCK.open("w")
        fcntl.flock(self._lock, fcntl.LOCK_EX)
        remove_stale_namespaces()
        try:
            self._build()
        except BaseException:
            self.__exit__()
            raise
        return self

    def _build(self) -> None:
        c = self.central.ns
        for host in (self.central, *self.sites):
            ip("netns", "add", host.ns)
            self._made.append(host.ns)
            ip("-n", host.ns, "link", "set", "lo", "up")
        desk = f"{self.tag}h"  # the desk's end, in this namespace: unique by pid
        ip("link", "add", desk, "type", "veth", "peer", "name", "c-desk", "netns", c)
        ip("addr", "add", f"{NET}.0.1/30", "dev", desk)
        ip("link", "set", desk, "up")
        ip("-n", c, "addr", "add", f"{NET}.0.2/30", "dev", "c-desk")
        ip("-n", c, "link", "set", "c-desk", "up")
        ip("route", "add", f"{NET}.0.0/16", "via", f"{NET}.0.2")
        self._route = True
        self.central.run(["sysctl", "-qw", "net.ipv4.ip_forward=1"]).check_returncode()
        for i, site in enumerate(self.sites, start=1):
            ip("-n", c, "link", "add", f"c-s{i}", "type", "veth", "peer", "name", "uplink")
            ip("-n", c, "link", "set", "uplink", "netns", site.ns)
            ip("-n", c, "addr", "add", f"{NET}.{i}.1/24", "dev", f"c-s{i}")
            ip("-n", c, "link", "set", f"c-s{i}", "up")
            ip("-n", site.ns, "addr", "add", f"{NET}.{i}.2/24", "dev", "uplink")
            ip("-n", site.ns, "link", "set", "uplink", "up")
            ip("-n", site.ns, "route", "add", "default", "via", f"{NET}.{i}.1")

    def cut(self, site: int) -> None:
        """Pull out site ``site``'s link (1-based): nothing passes until :meth:`mend`."""
        ip("-n", self.central.ns, "link", "set", f"c-s{site}", "down")

    def mend(self, site: int) -> None:
        """Plug site ``site``'s link back in (the site's default route comes back with it)."""
        ip("-n", self.central.ns, "link", "set", f"c-s{site}", "up")

    def __exit__(self, *_exc: object) -> None:
        for host in (*self.sites, self.central):
            for process in reversed(host.processes):
                process.stop()
        for ns in reversed(self._made):
            _kill_in_namespace(ns)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()
        if self._route:
            subprocess.run(["ip", "route", "del", f"{NET}.0.0/16"], capture_output=True)
            self._route = False
        if self._lock is not None:
            self._lock.close()
            self._lock = None


# --- the system on the topology --------------------------------------------------------------


def zenoh_env(mode: str, listen: str = "", connect: str = "") -> dict[str, str]:
    """``UAVORAN_ZENOH_*`` of a part."""
    env = {"UAVORAN_ZENOH_MODE": mode}
    if listen:
        env["UAVORAN_ZENOH_LISTEN"] = listen
    if connect:
        env["UAVORAN_ZENOH_CONNECT"] = connect
    return env


def local_router() -> dict[str, str]:
    """A client of its own host's router."""
    return zenoh_env("client", connect=f"tcp/127.0.0.1:{ZENOH_PORT}")


def uav_ids(sites: int, uavs_per_site: int) -> dict[int, list[str]]:
    """The UAV ids at each site (1-based): ``uav-s{i}-{j}``."""
    return {i: [f"uav-s{i}-{j}" for j in range(1, uavs_per_site + 1)] for i in range(1, sites + 1)}


@dataclass
class Central:
    """The central services as the desk reaches them (what the soak's driver and checks use
    of a running system)."""

    host: Host
    api_token: str
    session: Any = None

    @property
    def rapp_url(self) -> str:
        """The rApp's REST API."""
        return f"http://{self.host.address}:{RAPP_PORT}"

    @property
    def sdl_url(self) -> str:
        """The SDL's REST API."""
        return f"http://{self.host.address}:{SDL_PORT}"

    @property
    def auth_headers(self) -> dict[str, str]:
        """The rApp's bearer token."""
        return {"Authorization": f"Bearer {self.api_token}"}

    @property
    def database_url(self) -> str:
        """The SDL's SQLite database (read from the desk: the hosts share the disk)."""
        return f"sqlite:///{self.host.data_dir / 'sdl.sqlite3'}"


def start_system(
    topology: Topology, uavs_per_site: int, step_interval_ms: int, timeout_s: float = 300.0
) -> Central:
    """The central services, then each site's router and UAV agents; returns once every UAV
    agent is up (its liveliness token seen from the desk)."""
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    uavoran = str(BIN / "uavoran")
    c = topology.central
    token = secrets.token_urlsafe(24)
    services = {
        "UAVORAN_DATA_DIR": str(c.data_dir),
        "UAVORAN_API_TOKEN": token,
        **{f"UAVORAN_{p}_HOST": "0.0.0.0" for p in ("SDL", "XAPP", "RAPP")},
    }
    router = zenoh_env("router", listen=f"tcp/0.0.0.0:{ZENOH_PORT}")
    c.spawn("router", [uavoran, "serve", "router"], router)
    central = Central(c, token)
    desk = ZenohSettings(zenoh_mode="client", zenoh_connect=[f"tcp/{c.address}:{ZENOH_PORT}"])
    deadline = time.monotonic() + timeout_s
    while central.session is None:
        try:
            central.session = open_session(desk)
        except WireError:  # the router is still starting
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
    try:
        _start_parts(topology, central, services, uavs_per_site, step_interval_ms, timeout_s)
    except BaseException:
        central.session.close()
        raise
    return central


def _start_parts(
    topology: Topology,
    central: Central,
    services: dict[str, str],
    uavs_per_site: int,
    step_interval_ms: int,
    timeout_s: float,
) -> None:
    """The SDL, xApp and rApp at central, then each site's router and UAV agents; returns
    once every UAV agent's liveliness token is seen from the desk."""
    uavoran, c = str(BIN / "uavoran"), topology.central
    for part, ready in (("sdl", "/health"), ("xapp", "/health"), ("rapp", "/health")):
        c.spawn(part, [uavoran, "serve", part], {**services, **local_router()})
        port = {"sdl": SDL_PORT, "xapp": XAPP_PORT, "rapp": RAPP_PORT}[part]
        _wait_http(f"http://{c.address}:{port}{ready}", part, c, timeout_s)
    ids = uav_ids(len(topology.sites), uavs_per_site)
    for i, site in enumerate(topology.sites, start=1):
        upstream = f"tcp/{NET}.{i}.1:{ZENOH_PORT}"
        site.spawn("router", [uavoran, "serve", "router"], zenoh_env(
            "router", listen=f"tcp/0.0.0.0:{ZENOH_PORT}", connect=upstream
        ))  # fmt: skip
        for uav_id in ids[i]:
            env = {
                **local_router(),
                "UAVORAN_DATA_DIR": str(site.data_dir),
                "UAVORAN_UAV_ID": uav_id,
                "UAVORAN_UAV_STEP_INTERVAL_MS": str(step_interval_ms),
            }
            site.spawn(uav_id, [uavoran, "serve", "uav"], env)
    every = sorted(u for per in ids.values() for u in per)
    if not wait_for(lambda: alive_uavs(central) == every, timeout_s, interval_s=1.0):
        raise RuntimeError(f"UAV agents up: {alive_uavs(central)} of {every}")


def _wait_http(url: str, part: str, host: Host, timeout_s: float) -> None:
    def ready() -> bool:
        try:
            return httpx.get(url, timeout=2.0).status_code == 200
        except httpx.HTTPError:
            return False

    if not wait_for(ready, timeout_s, interval_s=0.5):
        tail = (host.data_dir / f"{part}.log").read_text()[-2000:]
        raise RuntimeError(f"{part} not up at {url} after {timeout_s:.0f} s:\n{tail}")


def alive_uavs(central: Central) -> list[str]:
    """The UAV agents whose liveliness token the desk sees."""
    replies = central.session.liveliness().get(keys.uav_alive(keys.ANY), timeout=2.0)
    return sorted(keys.uav_id_of(str(r.ok.key_expr)) for r in replies if r.ok is not None)


# --- the xApp's latency, as a UAV at a host sees it ------------------------------------------


def probe(connect: str, seconds: float, hz: float, scenario: str) -> dict[str, Any]:
    """Ask the xApp for actions at ``hz`` for ``seconds`` as a UAV does (a planning model's
    state, the scenario's latest root model), through the router at ``connect``; round trip
    p50/p99 [ms], requests, errors."""
    from uavoran.model.generalist import root_scenarios
    from uavoran.wire.messages import ActionReply, ActionRequest, ModelArtifact
    from uavoran.wire.query import request
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    session = open_session(ZenohSettings(zenoh_mode="client", zenoh_connect=[connect]))
    root = ""  # the model missions fly from, as the rApp picks it: the generalist, else base
    for name in root_scenarios():
        with contextlib.suppress(WireError):
            selector = keys.sdl_model_latest(name, weights=False)
            root = request(session, selector, ModelArtifact).model_id
            break
    message = ActionRequest(uav_id="probe", scenario=scenario, model_id=root, deadline_ms=50)
    message.state.position.x_m, message.state.position.y_m = 300.0, 300.0
    message.state.target.x_m, message.state.target.y_m = 1500.0, 1500.0
    message.state.last_move = -1
    message.state.reach_tolerance_m = 50.0
    with contextlib.suppress(WireError):  # the first asks the xApp to load and plan
        request(session, keys.xapp_action(), ActionReply, message, timeout_s=30.0)
    round_trips, errors = [], Counter()
    period, t_next = 1.0 / hz, time.perf_counter()
    t_end = t_next + seconds
    while (now := time.perf_counter()) < t_end:
        if now < t_next:
            time.sleep(t_next - now)
        t_next += period
        t0 = time.perf_counter()
        try:
            request(session, keys.xapp_action(), ActionReply, message, timeout_s=1.0)
        except WireError as exc:
            errors[type(exc).__name__] += 1
            continue
        round_trips.append((time.perf_counter() - t0) * 1e3)
    session.close()
    values = np.array(round_trips) if round_trips else np.array([np.nan])
    return {
        "requests": len(round_trips) + sum(errors.values()),
        "answered": len(round_trips),
        "errors": dict(errors),
        "round_trip_p50_ms": _rounded(np.percentile(values, 50)),
        "round_trip_p99_ms": _rounded(np.percentile(values, 99)),
    }


def _rounded(value: float) -> float | None:
    return None if not np.isfinite(value) else round(float(value), 2)


def probe_from(host: Host, connect: str, seconds: float, hz: float) -> dict[str, Any]:
    """:func:`probe` run in ``host`` (its own process there); its figures."""
    argv = [sys.executable, __file__, "probe", "--connect", connect]
    argv += ["--seconds", str(seconds), "--hz", str(hz)]
    done = host.run(argv, timeout_s=seconds + 120.0)
    if done.returncode != 0:
        raise RuntimeError(f"probe in {host.ns} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout)


def probes(topology: Topology, hosts: list[int], seconds: float, hz: float) -> dict[str, Any]:
    """Probes at ``hosts`` (0: central, i: site i), all at once, each through its own host's
    router; figures by host."""
    names = {i: "central" if i == 0 else f"site-{i}" for i in hosts}
    out: dict[str, Any] = {}

    def one(i: int) -> None:
        host = topology.central if i == 0 else topology.sites[i - 1]
        try:
            out[names[i]] = probe_from(host, f"tcp/127.0.0.1:{ZENOH_PORT}", seconds, hz)
        except (RuntimeError, subprocess.SubprocessError, ValueError) as exc:
            out[names[i]] = {"answered": 0, "errors": {"probe failed": 1}, "error": str(exc)}

    threads = [threading.Thread(target=one, args=(i,)) for i in hosts]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return dict(sorted(out.items()))


# --- missions while a site is cut off ---------------------------------------------------------


@dataclass
class SitesConfig:
    """What :func:`run_sites` runs.

    Attributes:
        sites, uavs_per_site: the topology (UAV agents per site host).
        cuts_s: site 1's link is pulled out for each of these in turn, mid-flight [s].
        calm_s: flying with every link up before the first cut and after each [s].
        step_interval_ms: a flight step's wall time [ms] (100: 10 Hz).
        probe_s, probe_hz: each latency probe's length [s] and request rate [Hz].
        ray: also run the study on a Ray head (central) and a worker (site 1).
        seed, scenarios, finetune_every, finetune_episodes, mission_timeout_s: the missions
            (as the soak's driver draws them).
        settle_timeout_s, drain_timeout_s: the waits after the last cut.
    """

    sites: int = 2
    uavs_per_site: int = 2
    cuts_s: tuple[float, ...] = (20.0, 90.0)
    calm_s: float = 30.0
    step_interval_ms: int = 100
    probe_s: float = 10.0
    probe_hz: float = 10.0
    ray: bool = False
    seed: int = 0
    scenarios: tuple[str, ...] = ("env1", "env2")
    finetune_every: int = 0
    finetune_episodes: tuple[int, int] = (8, 16)
    mission_timeout_s: float = 600.0
    settle_timeout_s: float = 300.0
    drain_timeout_s: float = 120.0


def fallback_actions(database_url: str, uavs: list[str], windows_ms: list[tuple[int, int]]):
    """Actions the ``uavs`` chose by their local fallback, in all and within ``windows_ms``
    (unix ms), read from the SDL's telemetry."""
    from sqlalchemy import create_engine, select

    from services.shared_data_layer.storage.tables import TelemetryRow

    engine = create_engine(database_url)
    try:
        with engine.connect() as db:
            rows = db.execute(
                select(TelemetryRow.time_unix_ms, TelemetryRow.local_fallback).where(
                    TelemetryRow.uav_id.in_(uavs), TelemetryRow.action >= 0
                )
            ).all()
    finally:
        engine.dispose()
    inside = [f for t, f in rows if any(a <= t <= b for a, b in windows_ms)]
    return {
        "actions": len(rows),
        "fallback": sum(bool(f) for _t, f in rows),
        "actions_while_cut": len(inside),
        "fallback_while_cut": sum(bool(f) for f in inside),
    }


def per_site(telemetry_by_mission: dict[str, Any], ledger: Ledger, ids: dict[int, list[str]]):
    """Missions by phase and telemetry sent/stored/lost/duplicated at each site."""
    uav_site = {u: i for i, per in ids.items() for u in per}
    out: dict[str, Any] = {}
    for i in ids:
        records = [r for r in ledger.records() if uav_site.get(r.uav_id) == i]
        out[f"site-{i}"] = {
            "uavs": len(ids[i]),
            "missions": dict(Counter(r.rapp_phase for r in records)),
        }
    for key in ("sent", "stored", "lost", "duplicated"):
        for i in ids:
            out[f"site-{i}"][f"telemetry_{key}"] = 0
    uav_of = {r.mission_id: r.uav_id for r in ledger.records()}
    for mission_id, figures in telemetry_by_mission.items():
        if uav_of.get(mission_id) not in uav_site:
            continue
        site = out[f"site-{uav_site[uav_of[mission_id]]}"]
        for key in ("sent", "stored", "lost", "duplicated"):
            site[f"telemetry_{key}"] += figures[key]
    return out


def run_sites(config: SitesConfig, root: Path) -> dict[str, Any]:
    """The topology, the system on it, the latency probes, the missions and cuts, the checks
    (and the Ray study with ``config.ray``); the report, ``ok`` and ``checks`` included."""
    t_start, speed_before = time.monotonic(), speed_index()
    ids = uav_ids(config.sites, config.uavs_per_site)
    report: dict[str, Any] = {
        "benchmark": "sites",
        "machine": machine(),
        "sites": config.sites,
        "uavs_per_site": config.uavs_per_site,
        "step_interval_ms": config.step_interval_ms,
        "cuts_s": list(config.cuts_s),
    }
    with Topology(config.sites, root) as topology:
        central = start_system(topology, config.uavs_per_site, config.step_interval_ms)
        try:
            report["started_s"] = round(time.monotonic() - t_start, 1)
            report["latency"] = {  # one host at a time, before any mission
                "idle": {
                    name: figures
                    for i in range(config.sites + 1)
                    for name, figures in probes(
                        topology, [i], config.probe_s, config.probe_hz
                    ).items()
                }
            }
            t0 = time.monotonic()

            def clock() -> float:
                return time.monotonic() - t0

            ledger = Ledger(clock)
            subscriber = observe_statuses(central, ledger)  # type: ignore[arg-type]
            every = [u for per in ids.values() for u in per]
            driver = Driver(central, ledger, config, clock, every)  # type: ignore[arg-type]
            thread = threading.Thread(target=driver.run, daemon=True)
            thread.start()
            cuts: list[dict[str, Any]] = []
            try:
                time.sleep(config.calm_s)
                for cut_s in config.cuts_s:
                    cuts.append(_cut(topology, central, cut_s, config, ids))
                    time.sleep(config.calm_s)
            finally:
                driver.stop_posting.set()
                driver.stop.set()
                thread.join()
            report["settle_s"] = settle(central, ledger, config.settle_timeout_s)  # type: ignore[arg-type]
            stored = drain(central.database_url, ledger, config.drain_timeout_s)
            board = rapp_board(central)
            subscriber.undeclare()
            report["cuts"] = cuts
            for when in ("before_cut", "while_cut"):
                report["latency"][f"other_sites_{when}"] = [c.pop(f"others_{when}") for c in cuts]
            report["missions"] = check_missions(ledger)
            report["telemetry"] = check_telemetry(stored, None)
            report["by_site"] = per_site(telemetry_by_mission(stored), ledger, ids)
            report["fallback_site_1"] = fallback_actions(
                central.database_url, ids[1], [(c["down_unix_ms"], c["up_unix_ms"]) for c in cuts]
            )
            report["disagreements"] = check_agreement(ledger, board, stored)
            if config.ray:
                try:
                    report["ray"] = run_ray_study(topology, root / "ray")
                except (RuntimeError, subprocess.SubprocessError) as exc:
                    report["ray"] = {"error": str(exc), "tasks_on_worker": 0, "runs_equal": False}
            report["dead_parts"] = [
                f"{h.ns}:{p.name}" for h in (topology.central, *topology.sites)
                for p in h.processes if not p.alive and not p.stopped
            ]  # fmt: skip
        finally:
            central.session.close()
    report["speed_index_updates_per_s"] = {"before": speed_before, "after": speed_index()}
    report["wall_s"] = round(time.monotonic() - t_start, 1)
    report["checks"] = checks_of(report)
    report["ok"] = all(report["checks"].values())
    return report


def _cut(
    topology: Topology,
    central: Central,
    cut_s: float,
    config: SitesConfig,
    ids: dict[int, list[str]],
) -> dict[str, Any]:
    """Site 1's link down for ``cut_s`` [s], then up: pulled out just after one of its UAVs
    launched (its step 5 seen), so that one flies the cut from its start. The other sites are
    probed just before and while it is cut, alike."""
    launched = threading.Event()

    def on_telemetry(sample: Any) -> None:
        with contextlib.suppress(WireError):
            t = decode(Telemetry, sample.payload, sample.encoding)
            if t.uav_id in ids[1] and 5 <= t.step <= 10:
                launched.set()

    others = list(range(2, config.sites + 1))
    probe_s = min(config.probe_s, max(1.0, cut_s - 5.0))  # the same as while cut
    before = probes(topology, others, probe_s, config.probe_hz) if others else {}
    watch = central.session.declare_subscriber(keys.uav_telemetry(keys.ANY), on_telemetry)
    took_off = launched.wait(120.0)
    watch.undeclare()
    flying = _flying(central, ids[1])
    down = time.monotonic()
    down_unix_ms = int(time.time() * 1e3)
    topology.cut(1)
    while_cut: dict[str, Any] = {}
    probing = threading.Thread(
        target=lambda: while_cut.update(
            probes(topology, others, probe_s, config.probe_hz) if others else {}
        )
    )
    probing.start()
    lost_after_s = None  # when the desk no longer saw any of site 1's UAVs
    while time.monotonic() - down < cut_s:
        if lost_after_s is None and not set(ids[1]) & set(alive_uavs(central)):
            lost_after_s = round(time.monotonic() - down, 1)
        time.sleep(0.5)
    topology.mend(1)
    up = time.monotonic()
    probing.join()
    back = wait_for(lambda: set(ids[1]) <= set(alive_uavs(central)), 120.0, interval_s=0.5)
    return {
        "cut_s": round(up - down, 1),
        "down_unix_ms": down_unix_ms,
        "up_unix_ms": down_unix_ms + round((up - down) * 1e3),
        "launched_before_cut": took_off,
        "flying_when_cut": flying,
        "site_1_lost_after_s": lost_after_s,
        "site_1_seen_again_after_s": round(time.monotonic() - up, 1) if back else None,
        "others_before_cut": before,
        "others_while_cut": while_cut,
    }


def _flying(central: Central, uavs: list[str]) -> list[str]:
    """The ``uavs`` whose mission the rApp has as flying now."""
    board = rapp_board(central) or {}
    return sorted(
        m["uav_id"]
        for m in board.values()
        if m["uav_id"] in uavs and m["status"] not in ("published", *FINAL_PHASES)
    )


def checks_of(report: dict[str, Any]) -> dict[str, bool]:
    """Each check of the report: True when it passed."""
    by_site = report["by_site"]
    checks = {
        "missions_completed_at_every_site": all(
            s["missions"].get("completed", 0) > 0 for s in by_site.values()
        ),
        "none_stuck": not report["missions"]["stuck"],
        "failures_have_reasons": not report["missions"]["failed_without_reason"],
        "telemetry_none_lost": report["telemetry"]["lost"] == 0,
        "telemetry_none_duplicated": report["telemetry"]["duplicated"] == 0,
        "cut_missions_in_flight": all(
            c["launched_before_cut"] and c["flying_when_cut"] for c in report["cuts"]
        ),
        "cut_site_lost_then_seen_again": all(
            c["site_1_lost_after_s"] is not None and c["site_1_seen_again_after_s"] is not None
            for c in report["cuts"]
        ),
        "fallback_while_cut": report["fallback_site_1"]["fallback_while_cut"] > 0
        or not report["cuts"],
        "others_answered_while_cut": all(
            figures["errors"] == {}
            for cut in report["latency"]["other_sites_while_cut"]
            for figures in cut.values()
        ),
        "rapp_agrees_with_sdl": not report["disagreements"],
        "no_part_died": not report["dead_parts"],
    }
    if "ray" in report:
        checks["ray_tasks_on_the_site_worker"] = report["ray"]["tasks_on_worker"] > 0
        checks["ray_runs_equal_local"] = report["ray"]["runs_equal"]
    return checks


# --- a study on the head (central) and a worker (site 1) --------------------------------------


def run_ray_study(topology: Topology, folder: Path) -> dict[str, Any]:
    """The quick study sent from central to a Ray head there with no CPUs of its own, a worker
    at site 1 with 2; the same study run locally (its own Ray); whether the worker's logs name
    the study's tasks and the runs are equal."""
    ray, uavoran = str(BIN / "ray"), str(BIN / "uavoran")
    central, site = topology.central, topology.sites[0]
    subprocess.run([ray, "get-auth-token", "--generate"], check=True, capture_output=True)
    head_temp = Path(tempfile.mkdtemp(prefix="rayc-", dir="/tmp"))  # short: socket paths
    worker_temp = Path(tempfile.mkdtemp(prefix="rays-", dir="/tmp"))
    nodes: list[Process] = []
    try:
        address = f"{central.address}:{RAY_PORT}"
        common = ["--disable-usage-stats", "--block"]
        head = [ray, "start", "--head", f"--port={RAY_PORT}", "--num-cpus=0"]
        head += ["--include-dashboard=false", f"--node-ip-address={central.address}"]
        nodes.append(central.spawn("ray-head", [*head, f"--temp-dir={head_temp}", *common], {}))
        if not wait_for(lambda: _ray_up(central, address), 120.0, interval_s=1.0):
            raise RuntimeError("the Ray head at central never came up")
        worker = [ray, "start", f"--address={address}", "--num-cpus=2"]
        worker += [f"--node-ip-address={site.address}", f"--temp-dir={worker_temp}"]
        nodes.append(site.spawn("ray-worker", [*worker, *common], {}))
        if not wait_for(lambda: _ray_cpus(central, address) >= 2, 120.0, interval_s=1.0):
            raise RuntimeError("the Ray worker at site 1 never joined the head")
        study = ["experiment", "transfer", "--quick", "--seeds", "1", "--cities", "env2"]
        study += ["--arms", "scratch,planning", "--json"]
        remote = central.run(
            [uavoran, *study, "--out", str(folder / "cluster"), "--address", address],
            timeout_s=1800,
        )
        local = _run_group([uavoran, *study, "--out", str(folder / "local"), "--jobs", "2"], 1800)
        tasks = _tasks_in_logs(worker_temp)
    finally:
        for node in reversed(nodes):
            node.stop()
        shutil.rmtree(head_temp, ignore_errors=True)
        shutil.rmtree(worker_temp, ignore_errors=True)
    cluster, here = (_runs_without_times(folder / kind / "runs") for kind in ("cluster", "local"))
    return {
        "study": " ".join(study),
        "cluster_status": remote.returncode,
        "cluster_stderr_tail": remote.stderr[-1500:] if remote.returncode else "",
        "local_status": local.returncode,
        "tasks_on_worker": len(tasks),
        "task_names": sorted(tasks),
        "runs": sorted(cluster),
        "runs_equal": bool(cluster) and cluster == here,
        "runs_differing": sorted(
            k for k in cluster.keys() | here.keys() if cluster.get(k) != here.get(k)
        ),
    }


def _run_group(argv: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    """``argv`` in this namespace in a process group of its own, which is killed whole (its
    local Ray with it) if it runs past ``timeout_s`` [s]."""
    popen = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        out, err = popen.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(popen.pid, signal.SIGKILL)
        popen.communicate()
        raise
    return subprocess.CompletedProcess(argv, popen.returncode, out, err)


def _runs_without_times(folder: Path) -> dict[str, Any]:
    """Each run's ``summary.json`` and ``heldout.json`` without what the clock and the
    machine's speed set (CPU and wall seconds, the speed index, the energy estimated from CPU
    time, the model id that carries its creation time, the files' paths): the learning
    figures, which must be equal wherever the run ran."""

    def clocked(key: str) -> bool:
        return (
            key in ("files", "model_id")
            or key.endswith(("cpu_s", "time_s", "wall_s"))
            or "speed_index" in key
            or key.startswith(("energy", "total_energy"))
        )

    def timeless(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: timeless(v) for k, v in value.items() if not clocked(k)}
        if isinstance(value, list):
            return [timeless(v) for v in value]
        return value

    runs: dict[str, Any] = {}
    for run in sorted(folder.glob("*")) if folder.is_dir() else []:
        runs[run.name] = {
            f.name: timeless(json.loads(f.read_text()))
            for f in (run / "summary.json", run / "heldout.json")
            if f.is_file()
        }
    return runs


def _ray_up(host: Host, address: str) -> bool:
    return host.run([str(BIN / "ray"), "health-check", "--address", address]).returncode == 0


def _ray_cpus(host: Host, address: str) -> float:
    done = host.run([str(BIN / "ray"), "status", "--address", address])
    match = re.search(r"([\d.]+)/([\d.]+) CPU", done.stdout)
    return float(match.group(2)) if match else 0.0


def _tasks_in_logs(temp: Path) -> set[str]:
    """Study task names (``env1-scratch-seed0``, ...) in a Ray node's worker logs."""
    names: set[str] = set()
    pattern = re.compile(rb"\b(?:base|env1|env2|munich|etoile)-[a-z-]+-seed\d+\b")
    for log in temp.glob("session_*/logs/worker-*"):
        with contextlib.suppress(OSError):
            names.update(m.decode() for m in pattern.findall(log.read_bytes()))
    return names


# --- the command -------------------------------------------------------------------------------


def _seconds_list(text: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in text.split(",") if v.strip())
    if any(not 0 < v <= 600 for v in values):
        raise argparse.ArgumentTypeError("each cut must be in (0, 600] s")
    return values


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    one = sub.add_parser("probe", help="(internal) the latency probe, in a host")
    one.add_argument("--connect", required=True)
    one.add_argument("--seconds", type=float, default=10.0)
    one.add_argument("--hz", type=float, default=10.0)
    one.add_argument("--scenario", default="env1")
    defaults = SitesConfig()
    parser.add_argument("--sites", type=int, default=defaults.sites)
    parser.add_argument("--uavs", type=int, default=defaults.uavs_per_site, help="per site")
    parser.add_argument("--cuts-s", type=_seconds_list, default=defaults.cuts_s)
    parser.add_argument("--calm-s", type=float, default=defaults.calm_s)
    parser.add_argument("--probe-s", type=float, default=defaults.probe_s)
    parser.add_argument("--probe-hz", type=float, default=defaults.probe_hz)
    parser.add_argument("--ray", action="store_true", help="also the study on Ray")
    parser.add_argument("--keep", type=Path, default=None, help="keep the hosts' files here")
    args = parser.parse_args()
    if args.command == "probe":
        print(strict_json(probe(args.connect, args.seconds, args.hz, args.scenario)))
        return 0
    config = SitesConfig(
        sites=args.sites,
        uavs_per_site=args.uavs,
        cuts_s=args.cuts_s,
        calm_s=args.calm_s,
        probe_s=args.probe_s,
        probe_hz=args.probe_hz,
        ray=args.ray,
    )
    holder = tempfile.TemporaryDirectory(prefix="uavoran-sites-") if args.keep is None else None
    with holder if holder is not None else contextlib.nullcontext():
        root = Path(holder.name) if holder is not None else args.keep
        report = run_sites(config, root)
    print(strict_json(report, indent=2))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
