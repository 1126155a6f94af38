"""Fault soak of the whole system: missions back to back on every UAV while parts die; prints
JSON and exits 1 when a check fails.

The launcher (:class:`services.launcher.System`) starts the router, the SDL, the xApp, the
rApp and ``--uavs`` UAV agents flying at 10 Hz (``UAVORAN_UAV_STEP_INTERVAL_MS=100``), on a
fresh SQLite file or, with ``--postgres URL``, a fresh schema there. For ``--minutes``:

- a driver keeps every UAV busy: as soon as its mission has settled (a final phase in the
  rApp, or the final ``MissionStatus`` the driver sees on Zenoh itself) it asks the rApp for
  the next one (``POST /v1/missions``, ``finetune_episodes: 0`` on ``base`` or ``env2``;
  every ``--finetune-every``-th mission a fine-tune of 8-16 episodes, whose model is uploaded
  with its parent). A POST the rApp does not answer (it is down, or the SDL behind it is) is
  retried later and is no mission;
- a chaos loop, seeded (``--seed``, :class:`random.Random`), waits a random time, then
  SIGKILLs the SDL, the xApp, the rApp or one UAV agent and restarts it after a random down
  time, or closes the Zenoh router for that time, or stops the whole system as Ctrl-C on
  ``uavoran up`` does and starts it again on the same data directory and ports (a launcher
  restart), or (PostgreSQL, ``--pg-cluster``) stops PostgreSQL at once (``pg_ctlcluster ...
  stop -m immediate``) and starts it again; it waits for the part to answer before the next
  fault. No part is made to die
  :data:`~services.launcher.MAX_DEATHS_PER_MINUTE` times within a minute (the launcher's
  rule). A part that dies on its own is logged as a crash and restarted.

Then posting stops, the chaos stops, every posted mission gets up to ``--settle-s`` to
settle, and each is checked:

- its final phase in the rApp (``completed`` / ``not_reached`` / ``failed``; a failure with
  a reason); ``stuck``: every mission with no final phase (its last phase in the rApp, or
  ``unknown_to_rapp``, and the last phase seen on Zenoh);
- its mission row, and for a flown one its result, stored once in the SDL;
- telemetry: sent (``steps + 1`` per flown mission), stored (distinct (uav, mission, step)
  rows), lost, duplicated (rows minus distinct), beside the SDL's ``/health`` counters
  (those of its last start);
- every model stored during the soak has a parent, and that parent is stored, and was
  announced (its ``ModelRegistered`` published: the SDL's outbox marks it); every fine-tune's
  training run is stored;
- the rApp's mission list agrees with the SDL (the same missions; flown ones reached or not
  in both).

Run from the repository root: ``python benchmarks/bench_soak.py [--uavs 10] [--minutes 5]
[--seed 0] [--fault-gap-s 5 20] [--down-s 1 10] [--postgres URL [--pg-cluster 15/main]]
[--log FILE]``.
"""

from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext, suppress
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from services.healthcheck import url_healthy
from services.launcher import MAX_DEATHS_PER_MINUTE, System, SystemConfig
from tests.support.system import has_base_model
from uavoran.jsonio import strict_json
from uavoran.speed import speed_index
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import MissionStatus

FINAL_PHASES = ("completed", "not_reached", "failed")
"""The rApp's final mission phases."""
FLOWN_PHASES = ("completed", "not_reached")
"""Final phases of a mission that was flown (it has a result)."""
UNKNOWN = "unknown_to_rapp"
"""The phase of a mission the rApp answers 404 for (it forgot it)."""
CHAOS_KINDS = ("sdl", "xapp", "rapp", "router", "uav", "launcher")
"""What the chaos loop breaks; ``postgres`` joins them on PostgreSQL with ``pg_cluster``."""
PARTS = ("sdl", "xapp", "rapp")
"""The chaos kinds that are launcher parts (SIGKILL, then restart); ``uav`` SIGKILLs one UAV
agent drawn at random the same way."""
HTTP_TIMEOUT_S = 10.0
"""Timeout of each REST read [s]."""
POST_TIMEOUT_S = 30.0
"""Timeout of a mission's POST [s] (the rApp asks the SDL for the base model first: a POST
given up on while the rApp still publishes would be a mission nobody follows)."""
POLL_INTERVAL_S = 2.0
"""How often the driver asks the rApp about missions not settled yet [s]."""
LOG_TAIL_LINES = 20_000
"""Log lines of the parts kept in memory."""
MAX_ERROR_LINES = 100
"""Error lines of the parts kept for the report."""


@dataclass
class SoakConfig:
    """What the soak runs.

    Attributes:
        uavs: UAV agents (``uav-1`` ... ``uav-N``).
        minutes: how long missions are posted and faults injected [min].
        seed: seeds the chaos (``random.Random(seed)``) and the missions' choices.
        database_url: the SDL's database; empty: SQLite in the data directory.
        pg_cluster: ``VERSION/NAME`` of the PostgreSQL cluster behind ``database_url``, for
            the ``postgres`` fault (``pg_ctlcluster``); None: no PostgreSQL faults.
        scenarios: where the missions go.
        finetune_every: every k-th mission fine-tunes first (0: none does).
        finetune_episodes: the fine-tunes' budget, drawn in this range [episodes].
        fault_gap_s: wait before each fault, drawn in this range, counted from the moment
            the previous fault's part answered again [s].
        down_s: how long a broken part stays down, drawn in this range [s].
        recover_timeout_s: longest wait for a part to answer after its restart [s].
        mission_timeout_s: the driver posts a UAV's next mission after this long even if the
            one in hand never settled (that one is still checked) [s].
        settle_timeout_s: longest wait, after the chaos, for every mission to settle [s].
        drain_timeout_s: longest wait, after that, for the SDL to hold every result and
            telemetry sample [s].
        step_interval_ms: a flight step's wall time (100: 10 Hz) [ms].
        bootstrap_episodes: the rApp's bootstrap training of ``base`` [episodes].
        log_path: every log line of the parts is also written there; None: kept in memory.
    """

    uavs: int = 10
    minutes: float = 5.0
    seed: int = 0
    database_url: str = ""
    pg_cluster: str | None = None
    scenarios: tuple[str, ...] = ("base", "env2")
    finetune_every: int = 5
    finetune_episodes: tuple[int, int] = (8, 16)
    fault_gap_s: tuple[float, float] = (5.0, 20.0)
    down_s: tuple[float, float] = (1.0, 10.0)
    recover_timeout_s: float = 120.0
    mission_timeout_s: float = 300.0
    settle_timeout_s: float = 180.0
    drain_timeout_s: float = 60.0
    step_interval_ms: int = 100
    bootstrap_episodes: int = 24
    log_path: Path | None = None


# --- the log -------------------------------------------------------------------------------


class LogSink:
    """Where the parts' log lines go: a bounded tail in memory (and a file if given); the
    error lines (``ERROR``, ``CRITICAL``, tracebacks) kept apart, the warnings counted by
    part."""

    def __init__(self, path: Path | None) -> None:
        self.lines: deque[str] = deque(maxlen=LOG_TAIL_LINES)
        self.errors: list[str] = []
        self.error_count = 0
        self.warnings_by_part: Counter[str] = Counter()
        self._file = path.open("a", buffering=1) if path is not None else None
        self._lock = threading.Lock()

    def __call__(self, line: str) -> None:
        """Take one line (``[part] message``)."""
        with self._lock:
            self.lines.append(line)
            if self._file is not None:
                self._file.write(line + "\n")
            if any(word in line for word in (" ERROR ", " CRITICAL ", "Traceback")):
                self.error_count += 1
                if len(self.errors) < MAX_ERROR_LINES:
                    self.errors.append(line)
            elif " WARNING " in line:
                self.warnings_by_part[line.split("]", 1)[0].lstrip("[")] += 1

    def tail(self, part: str, n: int = 15) -> list[str]:
        """The last ``n`` lines of ``part``."""
        with self._lock:
            mine = [line for line in self.lines if line.startswith(f"[{part}] ")]
        return mine[-n:]

    def close(self) -> None:
        """Close the file, if any."""
        if self._file is not None:
            self._file.close()


# --- the system ----------------------------------------------------------------------------


class Launcher:
    """The running system, which the chaos may restart whole: every attribute is the current
    :class:`~services.launcher.System`'s (its URLs and ports stay the same across restarts).

    Args:
        config: what the launcher starts.
        out: where the parts' log lines go.
    """

    def __init__(self, config: SystemConfig, out: Callable[[str], None]) -> None:
        self._out = out
        self.system = System(config, out=out)
        self.on_restart: list[Callable[[System], None]] = []
        """Called with the new system after each restart."""

    def __getattr__(self, name: str) -> Any:
        return getattr(self.system, name)

    def __enter__(self) -> Launcher:
        self.system.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.system.stop()

    def restart(self, down_s: float) -> None:
        """Stop every part (Ctrl-C on ``uavoran up``), wait ``down_s`` [s], start again."""
        config = self.system.config
        self.system.stop()
        time.sleep(down_s)
        self.system = System(config, out=self._out).start()
        for callback in self.on_restart:
            callback(self.system)


# --- the missions --------------------------------------------------------------------------


@dataclass
class MissionRecord:
    """A mission the driver posted, and what was seen of it.

    Attributes:
        mission_id, uav_id, scenario, finetune_episodes: as posted.
        posted_s: when the rApp accepted it [s since the soak began].
        rapp_phase: its last phase in the rApp (``unknown_to_rapp`` once the rApp answered
            404 for it).
        rapp_phases: every phase the rApp reported, in order.
        detail: the rApp's last detail (the failure reason of a failed one).
        zenoh_phase: the last phase of its ``MissionStatus`` seen on Zenoh by the driver.
        settled_s: when a final phase was first seen, in the rApp or on Zenoh [s].
    """

    mission_id: str
    uav_id: str
    scenario: str
    finetune_episodes: int
    posted_s: float
    rapp_phase: str = "published"
    rapp_phases: list[str] = field(default_factory=lambda: ["published"])
    detail: str = ""
    zenoh_phase: str = ""
    settled_s: float | None = None

    @property
    def final_in_rapp(self) -> bool:
        """Whether the rApp reported a final phase."""
        return self.rapp_phase in FINAL_PHASES

    @property
    def settled(self) -> bool:
        """Whether a final phase was seen anywhere (the UAV is free again)."""
        return self.final_in_rapp or self.zenoh_phase in FINAL_PHASES


class Ledger:
    """Every posted mission, updated by the driver and the Zenoh observer (thread-safe)."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self._missions: dict[str, MissionRecord] = {}
        self._current: dict[str, str] = {}
        self._lock = threading.Lock()

    def add(self, record: MissionRecord) -> None:
        """A mission just accepted: the one in hand of its UAV."""
        with self._lock:
            self._missions[record.mission_id] = record
            self._current[record.uav_id] = record.mission_id

    def current(self, uav_id: str) -> MissionRecord | None:
        """The last mission posted for ``uav_id``."""
        with self._lock:
            mission_id = self._current.get(uav_id)
            return self._missions.get(mission_id) if mission_id else None

    def records(self) -> list[MissionRecord]:
        """Every mission, in the order posted."""
        with self._lock:
            return list(self._missions.values())

    def unsettled_in_rapp(self) -> list[MissionRecord]:
        """The missions with no final phase in the rApp that it still knows."""
        return [r for r in self.records() if not r.final_in_rapp and r.rapp_phase != UNKNOWN]

    def from_rapp(self, mission_id: str, phase: str, detail: str) -> None:
        """The rApp's view of a mission (``phase`` ``unknown_to_rapp`` for a 404)."""
        with self._lock:
            record = self._missions[mission_id]
            if phase != record.rapp_phase:
                record.rapp_phases.append(phase)
            record.rapp_phase, record.detail = phase, detail or record.detail
            self._note_settled(record)

    def from_zenoh(self, status: MissionStatus) -> None:
        """A ``MissionStatus`` the driver's own subscriber received."""
        with self._lock:
            record = self._missions.get(status.mission_id)
            if record is None:
                return
            name = MissionStatus.Phase.Name(status.phase).removeprefix("PHASE_").lower()
            if record.zenoh_phase not in FINAL_PHASES:
                record.zenoh_phase = name
            self._note_settled(record)

    def _note_settled(self, record: MissionRecord) -> None:
        if record.settled_s is None and record.settled:
            record.settled_s = self._clock()


def observe_statuses(system: System, ledger: Ledger) -> Any:
    """Subscribe (the launcher's session) to every UAV's ``MissionStatus``; the subscriber."""
    assert system.session is not None

    def on_sample(sample: Any) -> None:
        with suppress(WireError):
            ledger.from_zenoh(decode(MissionStatus, sample.payload, sample.encoding))

    return system.session.declare_subscriber(keys.uav_mission_status(keys.ANY), on_sample)


class Driver:
    """Keeps every UAV busy with missions back to back (:meth:`run`, a thread).

    Args:
        system: the running system.
        ledger: where posted missions go.
        config: the soak's configuration.
        clock: seconds since the soak began.
        uav_ids: the UAVs it keeps busy (default ``uav-1`` ... ``uav-{config.uavs}``).
    """

    def __init__(
        self,
        system: Launcher,
        ledger: Ledger,
        config: SoakConfig,
        clock: Callable[[], float],
        uav_ids: list[str] | None = None,
    ) -> None:
        self._system, self._ledger, self._config, self._clock = system, ledger, config, clock
        self._uav_ids = uav_ids or [f"uav-{i}" for i in range(1, config.uavs + 1)]
        self._rng = random.Random(f"{config.seed}-missions")
        self._posted = 0
        self.post_refusals: Counter[str] = Counter()
        """POSTs that got no mission, by reason (retried later)."""
        self.stop_posting = threading.Event()
        self.stop = threading.Event()

    def run(self) -> None:
        """Until :attr:`stop`: follow the missions in the rApp, post while allowed."""
        with httpx.Client(timeout=HTTP_TIMEOUT_S) as client:
            while not self.stop.is_set():
                poll_rapp(client, self._system, self._ledger)
                if not self.stop_posting.is_set():
                    for uav_id in self._uav_ids:
                        if self._free(uav_id):
                            self._post(client, uav_id)
                self.stop.wait(POLL_INTERVAL_S)

    def _free(self, uav_id: str) -> bool:
        record = self._ledger.current(uav_id)
        if record is None or record.settled:
            return True
        return self._clock() - record.posted_s > self._config.mission_timeout_s

    def _next_body(self, uav_id: str) -> dict[str, Any]:
        """The next mission's request; fine-tunes every ``finetune_every``-th."""
        every = self._config.finetune_every
        finetune = every > 0 and (self._posted + 1) % every == 0
        return {
            "uav_id": uav_id,
            "scenario": self._rng.choice(self._config.scenarios),
            "finetune_episodes": self._rng.randint(*self._config.finetune_episodes)
            if finetune
            else 0,
            "seed": self._rng.randrange(2**32),
        }

    def _post(self, client: httpx.Client, uav_id: str) -> None:
        body = self._next_body(uav_id)
        url = f"{self._system.rapp_url}/v1/missions"
        try:
            response = client.post(
                url, json=body, headers=self._system.auth_headers, timeout=POST_TIMEOUT_S
            )
        except httpx.HTTPError as exc:
            self.post_refusals[type(exc).__name__] += 1
            return
        if response.status_code != 202:
            self.post_refusals[f"http_{response.status_code}"] += 1
            return
        self._posted += 1
        self._ledger.add(
            MissionRecord(
                mission_id=response.json()["mission_id"],
                uav_id=uav_id,
                scenario=body["scenario"],
                finetune_episodes=body["finetune_episodes"],
                posted_s=round(self._clock(), 1),
            )
        )


def poll_rapp(client: httpx.Client, system: System, ledger: Ledger) -> bool:
    """Ask the rApp about every mission it has not settled; False when it did not answer."""
    for record in ledger.unsettled_in_rapp():
        try:
            response = client.get(f"{system.rapp_url}/v1/missions/{record.mission_id}")
        except httpx.HTTPError:
            return False
        if response.status_code == 404:
            ledger.from_rapp(record.mission_id, UNKNOWN, "")
        elif response.status_code == 200:
            view = response.json()
            ledger.from_rapp(record.mission_id, view["status"], view.get("detail", ""))
        else:
            return False
    return True


# --- the chaos -----------------------------------------------------------------------------


@dataclass
class Fault:
    """One fault injected: what, when [s since the soak began], for how long [s], and how
    long the part took to answer again after it came back [s] (None: it never did)."""

    kind: str
    at_s: float
    down_s: float
    recovered_after_s: float | None = None
    error: str = ""


@dataclass
class Crash:
    """A part found dead that the chaos did not kill: its exit code and last log lines."""

    part: str
    at_s: float
    exit_code: int | None
    log_tail: list[str]
    restarted: bool


class Chaos:
    """Breaks one part at a time at random times (:meth:`run`, a thread), restarts parts
    that die on their own, and keeps every part under the launcher's deaths-a-minute rule.

    Args:
        system: the running system.
        config: the soak's configuration (``seed``, gaps, down times, PostgreSQL cluster).
        log: the parts' log (for crash reports).
        clock: seconds since the soak began.
    """

    def __init__(
        self, system: Launcher, config: SoakConfig, log: LogSink, clock: Callable[[], float]
    ) -> None:
        self._system, self._config, self._log, self._clock = system, config, log, clock
        self._rng = random.Random(config.seed)
        self._kinds = CHAOS_KINDS + (("postgres",) if config.pg_cluster else ())
        self._deaths: dict[str, list[float]] = {}
        self.faults: list[Fault] = []
        self.crashes: list[Crash] = []
        self.stop = threading.Event()

    def run(self) -> None:
        """Until :attr:`stop`: wait a random gap (watching for crashes), break something."""
        while not self.stop.is_set():
            gap_s = self._rng.uniform(*self._config.fault_gap_s)
            kind = self._rng.choice(self._kinds)
            down_s = round(self._rng.uniform(*self._config.down_s), 1)
            if self._watch(gap_s) or self.stop.is_set():
                return
            if len(self._recent_deaths(kind)) >= MAX_DEATHS_PER_MINUTE - 1:
                continue  # one more could stop the system (and a crash must not)
            self._inject(kind, down_s)

    def _watch(self, duration_s: float) -> bool:
        """Restart crashed parts for ``duration_s`` [s]; True if :attr:`stop` was set."""
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.restart_crashed()
            if self.stop.wait(0.5):
                return True
        return False

    def restart_crashed(self) -> None:
        """Log and restart every part that died on its own (unless it died too often)."""
        for part in list(self._system.parts):
            if part.alive:
                continue
            deaths = self._recent_deaths(part.name)
            deaths.append(time.monotonic())
            restart = len(deaths) < MAX_DEATHS_PER_MINUTE
            self.crashes.append(
                Crash(
                    part.name,
                    round(self._clock(), 1),
                    part.process.returncode,
                    self._log.tail(part.name),
                    restart,
                )
            )
            if restart:
                part.restart()

    def _recent_deaths(self, kind: str) -> list[float]:
        now = time.monotonic()
        self._deaths[kind] = [t for t in self._deaths.get(kind, []) if now - t < 60.0]
        return self._deaths[kind]

    def _inject(self, kind: str, down_s: float) -> None:
        fault = Fault(kind, round(self._clock(), 1), down_s)
        self.faults.append(fault)
        self._recent_deaths(kind).append(time.monotonic())
        try:
            self._break(kind, down_s)
        except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
            fault.error = f"{type(exc).__name__}: {exc}"
            return
        back = time.monotonic()
        if wait_for(lambda: self._answers(kind), self._config.recover_timeout_s):
            fault.recovered_after_s = round(time.monotonic() - back, 1)

    def _break(self, kind: str, down_s: float) -> None:
        if kind in (*PARTS, "uav"):
            name = kind if kind in PARTS else f"uav-{self._rng.randint(1, self._config.uavs)}"
            part = self._system.part(name)
            part.kill()
            time.sleep(down_s)
            part.restart()
        elif kind == "launcher":
            self._system.restart(down_s)
        elif kind == "router":
            self._system.restart_router(down_s=down_s)
        else:
            assert self._config.pg_cluster is not None
            version, name = self._config.pg_cluster.split("/", 1)
            command = ["pg_ctlcluster", version, name]
            subprocess.run([*command, "stop", "-m", "immediate"], check=True, capture_output=True)
            time.sleep(down_s)
            subprocess.run([*command, "start"], check=True, capture_output=True)

    def _answers(self, kind: str) -> bool:
        """Whether what ``kind`` broke works again."""
        try:
            return self._works(kind)
        except Exception:  # (a Zenoh session still reconnecting)
            return False

    def _works(self, kind: str) -> bool:
        system = self._system
        if kind == "xapp":
            return url_healthy(system.xapp_url)
        if kind == "rapp":
            return url_healthy(system.rapp_url)
        if kind in ("router", "uav"):
            return len(system.alive_uavs()) == self._config.uavs and has_base_model(system)
        if kind == "launcher":
            return (
                url_healthy(system.rapp_url)
                and url_healthy(system.xapp_url)
                and len(system.alive_uavs()) == self._config.uavs
                and has_base_model(system)
            )
        return url_healthy(system.sdl_url) and has_base_model(system)  # sdl, postgres


def wait_for(predicate: Callable[[], bool], timeout_s: float, interval_s: float = 0.5) -> bool:
    """Poll ``predicate`` every ``interval_s`` [s] until it holds or ``timeout_s`` [s] pass."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(interval_s)
    return True


# --- the checks ----------------------------------------------------------------------------


@dataclass
class Stored:
    """What the SDL's database holds of the soak's missions, read directly.

    Attributes:
        mission_rows, result_rows: rows per mission id (the posted ones).
        results: the stored result of each mission (``steps``, ``reached``, fine-tune).
        telemetry: per mission id, ``(rows, distinct steps, max step)`` over its UAV.
        models: every model: ``(parent_id, stored_unix_ms, announced)``.
        training_runs: the ids of the stored training runs.
    """

    mission_rows: dict[str, int]
    result_rows: dict[str, int]
    results: dict[str, dict[str, Any]]
    telemetry: dict[str, tuple[int, int, int]]
    models: dict[str, tuple[str | None, int, bool]]
    training_runs: set[str]


def read_database(database_url: str, mission_ids: list[str]) -> Stored:
    """The soak's rows in the SDL's database (SQLAlchemy, read only)."""
    from sqlalchemy import create_engine, distinct, func, select

    from services.shared_data_layer.storage.tables import (
        MissionResultRow,
        MissionRow,
        ModelRow,
        TelemetryRow,
        TrainingRunRow,
    )

    engine = create_engine(database_url)
    ids = set(mission_ids)
    try:
        with engine.connect() as db:
            missions = db.execute(select(MissionRow.id, func.count()).group_by(MissionRow.id))
            results = db.execute(
                select(MissionResultRow.id, func.count()).group_by(MissionResultRow.id)
            )
            result_rows = db.execute(
                select(
                    MissionResultRow.id,
                    MissionResultRow.steps,
                    MissionResultRow.reached,
                    MissionResultRow.finetuned_model_id,
                    MissionResultRow.training_run_id,
                )
            )
            telemetry = db.execute(
                select(
                    TelemetryRow.mission_id,
                    func.count(),
                    func.count(distinct(TelemetryRow.step)),
                    func.max(TelemetryRow.step),
                ).group_by(TelemetryRow.mission_id)
            )
            models = db.execute(
                select(ModelRow.id, ModelRow.parent_id, ModelRow.stored_unix_ms, ModelRow.announced)
            )
            runs = db.execute(select(TrainingRunRow.id))
            return Stored(
                mission_rows={i: n for i, n in missions if i in ids},
                result_rows={i: n for i, n in results if i in ids},
                results={
                    i: {"steps": s, "reached": r, "finetuned_model_id": f, "training_run_id": t}
                    for i, s, r, f, t in result_rows
                    if i in ids
                },
                telemetry={m: (n, d, top) for m, n, d, top in telemetry if m in ids},
                models={i: (p, t, bool(a)) for i, p, t, a in models},
                training_runs={i for (i,) in runs},
            )
    finally:
        engine.dispose()


def settle(system: System, ledger: Ledger, timeout_s: float) -> float:
    """Wait until the rApp reports every mission final (or has forgotten it); seconds."""
    start = time.monotonic()
    with httpx.Client(timeout=HTTP_TIMEOUT_S) as client:

        def settled() -> bool:
            return poll_rapp(client, system, ledger) and not ledger.unsettled_in_rapp()

        wait_for(settled, timeout_s, interval_s=POLL_INTERVAL_S)
    return round(time.monotonic() - start, 1)


def drain(database_url: str, ledger: Ledger, timeout_s: float) -> Stored:
    """Read the database until every mission the rApp says was flown has its result and
    all its telemetry (or ``timeout_s`` [s] pass); the last read."""
    ids = [r.mission_id for r in ledger.records()]
    flown = {r.mission_id for r in ledger.records() if r.rapp_phase in FLOWN_PHASES}
    deadline = time.monotonic() + timeout_s
    while True:
        stored = read_database(database_url, ids)
        complete = all(
            m in stored.results
            and stored.telemetry.get(m, (0, 0, 0))[1] >= stored.results[m]["steps"] + 1
            for m in flown | stored.results.keys()
        )
        if complete or time.monotonic() > deadline:
            return stored
        time.sleep(2.0)


def rapp_board(system: System) -> dict[str, dict[str, Any]] | None:
    """The rApp's whole mission list (``GET /v1/missions``) by id; None if it did not answer."""
    try:
        response = httpx.get(f"{system.rapp_url}/v1/missions", timeout=60.0)
        response.raise_for_status()
    except httpx.HTTPError:
        return None
    return {m["mission_id"]: m for m in response.json()["missions"]}


def sdl_json(system: System, path: str) -> tuple[int, Any]:
    """Status and JSON of an SDL REST ``path`` (0, None when it did not answer)."""
    try:
        response = httpx.get(f"{system.sdl_url}{path}", timeout=HTTP_TIMEOUT_S)
    except httpx.HTTPError:
        return 0, None
    return response.status_code, response.json() if response.content else None


def check_missions(ledger: Ledger) -> dict[str, Any]:
    """Final phases, stuck missions, failures without a reason, and final phases seen on
    Zenoh that differ from the rApp's (for information: the driver's own subscriber)."""
    records = ledger.records()
    stuck = [
        {
            "mission_id": r.mission_id,
            "uav_id": r.uav_id,
            "finetune_episodes": r.finetune_episodes,
            "posted_s": r.posted_s,
            "rapp_phase": r.rapp_phase,
            "rapp_phases": r.rapp_phases,
            "zenoh_phase": r.zenoh_phase or None,
        }
        for r in records
        if not r.final_in_rapp
    ]
    unexplained = [
        r.mission_id for r in records if r.rapp_phase == "failed" and not r.detail.strip()
    ]
    reasons = Counter(
        _reason(r.detail) for r in records if r.rapp_phase == "failed" and r.detail.strip()
    )
    differ = [
        {"mission_id": r.mission_id, "rapp": r.rapp_phase, "zenoh": r.zenoh_phase}
        for r in records
        if r.final_in_rapp and r.zenoh_phase in FINAL_PHASES and r.zenoh_phase != r.rapp_phase
    ]
    return {
        "posted": len(records),
        "finetunes": sum(r.finetune_episodes > 0 for r in records),
        "final_phase_differs_on_zenoh": differ,
        "by_phase": dict(Counter(r.rapp_phase for r in records)),
        "stuck": stuck,
        "failed_without_reason": unexplained,
        "failure_reasons": dict(reasons),
    }


def _reason(detail: str) -> str:
    """A failure reason without its ids (so equal reasons count together)."""
    return detail.split(":", 1)[0][:60] if ":" in detail else detail[:60]


def check_sdl(ledger: Ledger, stored: Stored, system: System) -> dict[str, Any]:
    """Mission rows and results stored once; the SDL's REST view of each mission."""
    records = ledger.records()
    flown = [r.mission_id for r in records if r.rapp_phase in FLOWN_PHASES]
    rest_missing = [r.mission_id for r in records if sdl_json(system, _mission(r))[0] != 200]
    return {
        "missions_missing": [
            r.mission_id for r in records if r.mission_id not in stored.mission_rows
        ],
        "missions_missing_rest": rest_missing,
        "results_missing": [m for m in flown if m not in stored.results],
        "stored_more_than_once": sorted(
            m
            for rows in (stored.mission_rows, stored.result_rows)
            for m, n in rows.items()
            if n > 1
        ),
    }


def _mission(record: MissionRecord) -> str:
    return f"/v1/missions/{record.mission_id}"


def telemetry_by_mission(stored: Stored) -> dict[str, dict[str, int]]:
    """Per mission with a stored result: samples sent (``steps + 1``), stored (distinct steps
    up to the result's), lost, duplicated (rows beyond the distinct steps) and stored past the
    result's last step."""
    out = {}
    for mission_id, result in stored.results.items():
        n = result["steps"] + 1
        rows, distinct, top = stored.telemetry.get(mission_id, (0, 0, -1))
        out[mission_id] = {
            "sent": n,
            "stored": min(distinct, n),
            "lost": n - min(distinct, n),
            "duplicated": rows - distinct,
            "past_the_result": max(0, top + 1 - n),
        }
    return out


def check_telemetry(stored: Stored, health: dict[str, Any] | None) -> dict[str, Any]:
    """Samples sent (``steps + 1`` per stored result) against the rows stored."""
    by_mission = telemetry_by_mission(stored)
    per = list(by_mission.values())
    sent, stored_steps = sum(f["sent"] for f in per), sum(f["stored"] for f in per)
    lost_by_mission = {m: f["lost"] for m, f in by_mission.items() if f["lost"]}
    unflown = {m: t[0] for m, t in stored.telemetry.items() if m not in stored.results}
    holes = {  # a mission that ended without a result (its UAV restarted) keeps every step
        m: top + 1 - distinct
        for m, (_rows, distinct, top) in stored.telemetry.items()
        if m not in stored.results and distinct < top + 1
    }
    return {
        "sent": sent,
        "stored": stored_steps,
        "lost": sent - stored_steps,
        "duplicated": sum(f["duplicated"] for f in per),
        "steps_past_the_result": sum(f["past_the_result"] for f in per),
        "lost_by_mission": lost_by_mission,
        "rows_of_missions_without_result": unflown,
        "steps_missing_in_missions_without_result": holes,
        "sdl_health": (health or {}).get("telemetry"),
    }


def check_models(stored: Stored, since_unix_ms: int) -> dict[str, Any]:
    """Every model stored since ``since_unix_ms`` and every fine-tune a result names: stored,
    with a stored parent; every fine-tune's training run stored."""
    uploaded = {m for m, (_p, t, _a) in stored.models.items() if t >= since_unix_ms}
    named = {r["finetuned_model_id"] for r in stored.results.values() if r["finetuned_model_id"]}
    runs = {r["training_run_id"] for r in stored.results.values() if r["finetuned_model_id"]}
    missing = sorted(named - stored.models.keys())
    orphans = sorted(
        m
        for m in (uploaded | named) & stored.models.keys()
        if not stored.models[m][0] or stored.models[m][0] not in stored.models
    )
    return {
        "uploaded": len(uploaded | named),
        "with_parent": len((uploaded | named) & stored.models.keys()) - len(orphans),
        "named_by_results_not_stored": missing,
        "without_stored_parent": orphans,
        "training_runs_missing": sorted(r for r in runs if r not in stored.training_runs),
        "unannounced": sorted(m for m in uploaded if not stored.models[m][2]),
    }


def check_agreement(
    ledger: Ledger, board: dict[str, dict[str, Any]] | None, stored: Stored
) -> list[dict[str, str]]:
    """Where the rApp's mission list and the SDL disagree about the posted missions."""
    if board is None:
        return [{"mission_id": "*", "what": "the rApp did not answer GET /v1/missions"}]
    found: list[dict[str, str]] = []
    for record in ledger.records():
        mission_id = record.mission_id
        view = board.get(mission_id)
        in_sdl = mission_id in stored.mission_rows
        result = stored.results.get(mission_id)
        if view is None:
            found.append({"mission_id": mission_id, "what": f"not in the rApp (SDL row {in_sdl})"})
            continue
        if not in_sdl:
            found.append({"mission_id": mission_id, "what": "in the rApp, no SDL mission row"})
        phase, outcome = view["status"], view.get("result")
        if (phase in FLOWN_PHASES) != (result is not None):
            what = f"rApp {phase}, SDL result {'stored' if result else 'none'}"
            found.append({"mission_id": mission_id, "what": what})
        elif result is not None and (
            (phase == "completed") != result["reached"]
            or outcome is None
            or outcome["reached"] != result["reached"]
        ):
            what = f"rApp {phase}, SDL reached={result['reached']}"
            found.append({"mission_id": mission_id, "what": what})
    return found


def checks_of(report: dict[str, Any]) -> dict[str, bool]:
    """Each check of the report: True when it passed."""
    missions, sdl, telemetry = report["missions"], report["sdl"], report["telemetry"]
    models = report["models"]
    return {
        "missions_flown": sum(missions["by_phase"].get(p, 0) for p in FLOWN_PHASES) > 0,
        "none_stuck": not missions["stuck"],
        "failures_have_reasons": not missions["failed_without_reason"],
        "missions_stored": not sdl["missions_missing"] and not sdl["missions_missing_rest"],
        "results_stored": not sdl["results_missing"],
        "stored_once": not sdl["stored_more_than_once"],
        "telemetry_none_lost": telemetry["lost"] == 0,
        "telemetry_none_duplicated": telemetry["duplicated"] == 0,
        "telemetry_of_unfinished_missions_whole": not telemetry[
            "steps_missing_in_missions_without_result"
        ],
        "models_announced": not models["unannounced"],
        "models_with_parents": models["uploaded"] == models["with_parent"]
        and not models["named_by_results_not_stored"]
        and not models["training_runs_missing"],
        "rapp_agrees_with_sdl": not report["disagreements"],
        "no_crashes": not report["crashes"],
        "every_fault_recovered": all(
            f["recovered_after_s"] is not None and not f["error"] for f in report["fault_log"]
        ),
    }


# --- the soak ------------------------------------------------------------------------------


def system_config(config: SoakConfig, data_dir: Path) -> SystemConfig:
    """The launcher's configuration: free ports, a small bootstrap training of ``base`` (the
    root the soak's missions fly from, as when its figures were measured), 10 Hz flights."""
    return SystemConfig(
        uavs=config.uavs,
        data_dir=data_dir,
        database_url=config.database_url,
        zenoh_port=0,
        rapp_port=0,
        xapp_port=0,
        sdl_port=0,
        bootstrap_root="base",
        bootstrap_episodes=config.bootstrap_episodes,
        extra_env={"UAVORAN_UAV_STEP_INTERVAL_MS": str(config.step_interval_ms)},
    )


@contextmanager
def _threads(*targets: Callable[[], None]) -> Iterator[list[threading.Thread]]:
    threads = [threading.Thread(target=t, daemon=True) for t in targets]
    for thread in threads:
        thread.start()
    yield threads


def run_soak(config: SoakConfig, data_dir: Path | None = None) -> dict[str, Any]:
    """The soak (module docstring); the report, ``ok`` and ``checks`` included.

    Args:
        config: what to run.
        data_dir: the system's data directory (SQLite file, token, journal); default a
            temporary one, removed afterwards.
    """
    t_start = time.monotonic()
    speed_before = speed_index()
    holder = tempfile.TemporaryDirectory(prefix="uavoran-soak-") if data_dir is None else None
    with holder if holder is not None else nullcontext():
        directory = Path(holder.name) if holder is not None else data_dir
        assert directory is not None
        database_url = config.database_url or f"sqlite:///{directory / 'sdl.sqlite3'}"
        log = LogSink(config.log_path)
        try:
            with Launcher(system_config(config, directory), out=log) as system:
                if not wait_for(lambda: has_base_model(system), 600):
                    raise RuntimeError("no base model after 600 s:\n" + "\n".join(log.tail("rapp")))
                report = _soak(system, config, log, database_url)
        finally:
            log.close()
    report["speed_index_updates_per_s"] = {"before": speed_before, "after": speed_index()}
    report["wall_s"] = round(time.monotonic() - t_start, 1)
    return report


def _soak(system: Launcher, config: SoakConfig, log: LogSink, database_url: str) -> dict[str, Any]:
    """Drive and break the running ``system`` for ``config.minutes``, settle, check."""
    t0 = time.monotonic()
    since_unix_ms = int(time.time() * 1e3)

    def clock() -> float:
        return time.monotonic() - t0

    ledger = Ledger(clock)
    subscribers = [observe_statuses(system.system, ledger)]
    system.on_restart.append(lambda new: subscribers.append(observe_statuses(new, ledger)))
    driver = Driver(system, ledger, config, clock)
    chaos = Chaos(system, config, log, clock)
    with _threads(driver.run, chaos.run) as (driver_thread, chaos_thread):
        time.sleep(config.minutes * 60.0)
        driver.stop_posting.set()
        chaos.stop.set()
        chaos_thread.join()  # (after the fault in hand, its part back)
        chaos.restart_crashed()
        driver.stop.set()
        driver_thread.join()
    soak_s = round(clock(), 1)
    settle_s = settle(system, ledger, config.settle_timeout_s)
    stored = drain(database_url, ledger, config.drain_timeout_s)
    board = rapp_board(system)
    _status, health = sdl_json(system, "/health")
    subscribers[-1].undeclare()  # (the others went with their sessions)
    report: dict[str, Any] = {
        "benchmark": "fault_soak",
        "machine": machine(),
        "seed": config.seed,
        "database": database_url.split(":", 1)[0].split("+", 1)[0],
        "uavs": config.uavs,
        "minutes": config.minutes,
        "soak_s": soak_s,
        "settle_s": settle_s,
        "faults": dict(Counter(f.kind for f in chaos.faults)),
        "fault_log": [asdict(f) for f in chaos.faults],
        "crashes": [asdict(c) for c in chaos.crashes],
        "post_refusals": dict(driver.post_refusals),
        "missions": check_missions(ledger),
        "sdl": check_sdl(ledger, stored, system),
        "telemetry": check_telemetry(stored, health),
        "models": check_models(stored, since_unix_ms),
        "disagreements": check_agreement(ledger, board, stored),
        "rapp_missions_not_posted": sorted(
            (board or {}).keys() - {r.mission_id for r in ledger.records()}
        ),
        "log_error_lines": log.error_count,
        "log_errors": log.errors,
        "log_warnings_by_part": dict(log.warnings_by_part),
    }
    report["stuck"] = len(report["missions"]["stuck"])
    report["checks"] = checks_of(report)
    report["ok"] = all(report["checks"].values())
    return report


@contextmanager
def postgres_schema(url: str) -> Iterator[str]:
    """``url`` narrowed to a fresh schema, dropped afterwards (on a new connection: the
    server may have been restarted since; a drop that fails is a warning on stderr)."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url
    from sqlalchemy.pool import NullPool

    base = make_url(url)
    schema = f"sdl_soak_{uuid.uuid4().hex[:8]}"

    def execute(statement: str) -> None:
        engine = create_engine(base, poolclass=NullPool)
        try:
            with engine.begin() as connection:
                connection.execute(text(statement))
        finally:
            engine.dispose()

    execute(f'CREATE SCHEMA "{schema}"')
    try:
        narrowed = base.update_query_dict({"options": f"-csearch_path={schema}"})
        yield narrowed.render_as_string(hide_password=False)
    finally:
        try:
            execute(f'DROP SCHEMA "{schema}" CASCADE')
        except Exception as exc:
            print(f"warning: schema {schema} not dropped: {exc}", file=sys.stderr)


def main() -> int:
    """Parse the options, run the soak, print its JSON; 1 when a check failed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=10)
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--postgres", help="PostgreSQL URL (a fresh schema there); default SQLite")
    parser.add_argument(
        "--pg-cluster",
        default="15/main",
        help="VERSION/NAME of that server's cluster, for the postgres fault (pg_ctlcluster)",
    )
    parser.add_argument(
        "--fault-gap-s",
        type=float,
        nargs=2,
        default=SoakConfig.fault_gap_s,
        metavar=("MIN", "MAX"),
        help="wait before each fault, from the moment the last one's part answered [s]",
    )
    parser.add_argument(
        "--down-s",
        type=float,
        nargs=2,
        default=SoakConfig.down_s,
        metavar=("MIN", "MAX"),
        help="how long a broken part stays down [s]",
    )
    parser.add_argument("--finetune-every", type=int, default=5)
    parser.add_argument("--settle-s", type=float, default=180.0)
    parser.add_argument("--log", type=Path, help="write every log line of the parts there")
    args = parser.parse_args()
    config = SoakConfig(
        uavs=args.uavs,
        minutes=args.minutes,
        seed=args.seed,
        finetune_every=args.finetune_every,
        fault_gap_s=tuple(args.fault_gap_s),
        down_s=tuple(args.down_s),
        settle_timeout_s=args.settle_s,
        log_path=args.log,
    )
    if args.postgres:
        config.pg_cluster = args.pg_cluster
        with postgres_schema(args.postgres) as url:
            config.database_url = url
            report = run_soak(config)
            print(strict_json(report, indent=2), flush=True)
    else:
        report = run_soak(config)
        print(strict_json(report, indent=2))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
