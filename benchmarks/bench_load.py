"""Load benchmark of the Shared Data Layer: many UAVs publishing Telemetry at once; prints JSON.

This process runs a Zenoh router on a loopback port and the SDL (client of the router) on the
database given. The UAVs run in a second process, as they are other machines (in this process
they would share the SDL's interpreter lock): one thread and one Zenoh session per UAV, each
publishing the real ``Telemetry`` message on its real key ``oran/v1/uav/{uav_id}/telemetry``
through the project's codec, with congestion control BLOCK as the UAV agent does, at a fixed
rate (absolute schedule, start times spread over one period).

Figures:
- ``sent``, ``stored`` (distinct (uav, mission, step) rows), ``lost`` (sent, not stored),
  ``duplicates`` (rows stored more than once): zero loss means ``lost == duplicates == 0``;
- ``publish_rate_per_s`` achieved against the offered ``uavs x rate_hz``, and the time one
  ``put`` took (p50 / p99 / max [ms]; BLOCK would show here);
- ``lag_ms``: from a sample's ``time_unix_ms`` (set just before its put) to the commit of its
  row, p50 / p99 / max [ms] (the SDL's flush interval is its floor on a quiet system);
- ``write_ms``: one batch transaction (decode + insert + commit) p50 / p99 / max [ms], the
  batch sizes, and the deepest backlog seen in the SDL's queue.

The commit times come from wrapping the SDL's batch writer (``TelemetryWriter._write``) in
this process: the wrapper only keeps references to the batches, decoded after the run.

Run from the repository root: ``python benchmarks/bench_load.py [--uavs 50] [--rate-hz 10]
[--duration-s 60] [--database-url URL] [--postgres URL]``. Without ``--database-url`` it
runs on a fresh SQLite file and then, when a PostgreSQL URL is given (``--postgres``,
default UAVORAN_TEST_POSTGRES_URL), on a fresh schema there (dropped afterwards).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine
from bench_sdl import free_endpoint, postgres_schema

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.tables import TelemetryRow
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from uavoran.jsonio import strict_json
from uavoran.wire import keys
from uavoran.wire.codec import parse
from uavoran.wire.messages import Telemetry
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

DRAIN_TIMEOUT_S = 60.0
"""Longest wait, after the last put, for the SDL to write every received sample [s]."""


# --- the UAV process -----------------------------------------------------------------------


def uav_id_of(i: int) -> str:
    """The id of simulated UAV ``i``."""
    return f"load-uav-{i:03d}"


def publish_uavs(
    endpoint: str, uavs: int, rate_hz: float, duration_s: float, mission_id: str
) -> dict:
    """``uavs`` threads, one Zenoh session each, publishing Telemetry of ``mission_id`` at
    ``rate_hz`` for ``duration_s`` [s] (``round(duration_s * rate_hz)`` samples each); steps
    sent per UAV, the time from the first put to the last [s], and each put's time [ms]."""
    import zenoh

    from uavoran.wire.codec import encode

    sessions = [open_session(ZenohSettings(zenoh_connect=[endpoint])) for _ in range(uavs)]
    publishers = [
        session.declare_publisher(
            keys.uav_telemetry(uav_id_of(i)), congestion_control=zenoh.CongestionControl.BLOCK
        )
        for i, session in enumerate(sessions)
    ]
    for publisher in publishers:  # the SDL's subscriber is there before the first put
        while not publisher.matching_status.matching:
            time.sleep(0.01)
    period_s = 1.0 / rate_hz
    steps = round(duration_s * rate_hz)
    sent = [0] * uavs
    put_s: list[list[float]] = [[] for _ in range(uavs)]
    start = threading.Barrier(uavs + 1)

    def uav(i: int) -> None:
        start.wait()
        t_first = time.perf_counter() + (i * 0.6180339887 % 1.0) * period_s
        for step in range(steps):
            if (wait_s := t_first + step * period_s - time.perf_counter()) > 0:
                time.sleep(wait_s)
            sample = Telemetry(
                uav_id=uav_id_of(i),
                mission_id=mission_id,
                step=step,
                time_unix_ms=time.time_ns() // 1_000_000,
                x_m=10.0 * step,
                y_m=float(i),
                altitude_m=100.0,
                action=step % 4,
                sinr_db=3.0,
                outage=0.1,
                energy_wh=0.01 * step,
            )
            data, encoding = encode(sample)
            t0 = time.perf_counter()
            publishers[i].put(data, encoding=encoding)
            put_s[i].append(time.perf_counter() - t0)
            sent[i] += 1

    threads = [threading.Thread(target=uav, args=(i,), daemon=True) for i in range(uavs)]
    for thread in threads:
        thread.start()
    start.wait()
    t0 = time.perf_counter()
    for thread in threads:
        thread.join()
    elapsed_s = time.perf_counter() - t0
    for session in sessions:
        session.close()
    return {
        "sent_by_uav": {uav_id_of(i): n for i, n in enumerate(sent)},
        "publish_s": elapsed_s,
        "put_ms": np.concatenate([np.asarray(p, float) for p in put_s]) * 1e3,
    }


# --- this process: router, SDL -------------------------------------------------------------


class BatchRecorder:
    """Wraps the batch write of ``writer`` (a TelemetryWriter): keeps each batch, its commit
    time [ms since the epoch], its duration [ms] and the backlog (rows received, not yet
    written) when it began; decoded only after the run."""

    def __init__(self, writer: TelemetryWriter) -> None:
        self._writer = writer
        self._write = writer._write
        self.batches: list[tuple[float, float, list[tuple[str, bytes, str]]]] = []
        self.max_backlog_rows = 0
        writer._write = self  # type: ignore[method-assign]

    def __call__(self, batch: list[tuple[str, bytes, str]]) -> int:
        """Write ``batch`` as the SDL would, and note when."""
        stats = self._writer.stats
        self.max_backlog_rows = max(self.max_backlog_rows, stats.received - stats.written)
        t0 = time.perf_counter()
        written = self._write(batch)
        committed_unix_ms = time.time_ns() / 1e6
        self.batches.append((committed_unix_ms, (time.perf_counter() - t0) * 1e3, batch))
        return written

    def lag_ms(self) -> np.ndarray:
        """Per sample written: commit time minus its ``time_unix_ms`` [ms]."""
        return np.array(
            [
                committed - parse(Telemetry, payload).time_unix_ms
                for committed, _duration, batch in self.batches
                for _key, payload, _encoding in batch
            ]
        )


def stored_rows(sdl: SharedDataLayer, mission_id: str) -> dict[tuple[str, int], int]:
    """How many rows each (uav, step) of ``mission_id`` has in the SDL's database."""
    from sqlalchemy import func, select

    query = (
        select(TelemetryRow.uav_id, TelemetryRow.step, func.count())
        .where(TelemetryRow.mission_id == mission_id)
        .group_by(TelemetryRow.uav_id, TelemetryRow.step)
    )
    with sdl.sessions() as session:
        return {(uav, step): n for uav, step, n in session.execute(query)}


def run_load(
    database_url: str, uavs: int, rate_hz: float, duration_s: float, endpoint: str | None = None
) -> dict:
    """``uavs`` UAVs (a second process) publishing at ``rate_hz`` for ``duration_s`` [s] into
    an SDL on ``database_url`` (this process, client of a router on ``endpoint``, or of one
    started here); every figure of the module docstring, and ``missing`` / ``duplicated``:
    up to 10 (uav, step) examples of each."""
    router = None
    if endpoint is None:
        endpoint = free_endpoint()
        router = open_session(ZenohSettings(zenoh_mode="router", zenoh_listen=[endpoint]))
    mission_id = f"load-{uuid.uuid4().hex[:12]}"
    settings = SdlSettings(zenoh_connect=[endpoint], database_url=database_url)
    ctx = mp.get_context("spawn")
    try:
        with SharedDataLayer(settings, rest=False) as sdl:
            recorder = BatchRecorder(sdl.telemetry)
            with ctx.Pool(1) as pool:
                job = (endpoint, uavs, rate_hz, duration_s, mission_id)
                published = pool.apply(publish_uavs, job)
            sent = sum(published["sent_by_uav"].values())
            stats = sdl.telemetry.stats
            deadline = time.monotonic() + DRAIN_TIMEOUT_S
            while stats.written + stats.rejected + stats.failed < sent:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.01)
            rows = stored_rows(sdl, mission_id)
            sdl_stats = {
                "received": stats.received,
                "written": stats.written,
                "rejected": stats.rejected,
                "failed": stats.failed,
            }
    finally:
        if router is not None:
            router.close()
    expected = {(u, s) for u, n in published["sent_by_uav"].items() for s in range(n)}
    missing = sorted(expected - rows.keys())
    duplicated = sorted(k for k, n in rows.items() if n > 1)
    lag_ms = recorder.lag_ms()
    write_ms = np.array([duration for _c, duration, _b in recorder.batches])
    batch_rows = np.array([len(batch) for _c, _d, batch in recorder.batches])
    return {
        "database": database_url.split(":", 1)[0].split("+", 1)[0],
        "uavs": uavs,
        "rate_hz_per_uav": rate_hz,
        "duration_s": duration_s,
        "mission_id": mission_id,
        "sent": sent,
        "stored": len(rows.keys() & expected),
        "lost": len(missing),
        "duplicates": len(duplicated),
        "missing": [list(k) for k in missing[:10]],
        "duplicated": [list(k) for k in duplicated[:10]],
        "offered_rate_per_s": uavs * rate_hz,
        "publish_rate_per_s": round(sent / published["publish_s"], 1),
        "put_ms": _summary(published["put_ms"]),
        "lag_ms": _summary(lag_ms),
        "write_ms": _summary(write_ms),
        "batches": len(batch_rows),
        "batch_rows": {"mean": _round(batch_rows.mean()), "max": int(batch_rows.max())}
        if len(batch_rows)
        else None,
        "max_backlog_rows": recorder.max_backlog_rows,
        "sdl_stats": sdl_stats,
        "batch_size": settings.telemetry_batch_size,
        "flush_interval_s": settings.telemetry_flush_interval_s,
    }


def _round(value: float) -> float:
    return round(float(value), 3)


def _summary(values: np.ndarray) -> dict | None:
    """p50 / p99 / max of ``values``."""
    if not len(values):
        return None
    return {
        "p50": _round(np.percentile(values, 50)),
        "p99": _round(np.percentile(values, 99)),
        "max": _round(values.max()),
    }


def main() -> dict:
    """One run per database: the URL given, or SQLite and then PostgreSQL."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=50)
    parser.add_argument("--rate-hz", type=float, default=10.0, help="per UAV [1/s]")
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--database-url", help="only this database (default: SQLite, then PG)")
    parser.add_argument("--postgres", default=os.environ.get("UAVORAN_TEST_POSTGRES_URL"))
    args = parser.parse_args()
    load = (args.uavs, args.rate_hz, args.duration_s)
    results: dict = {"benchmark": "telemetry_load", "machine": machine(), "runs": []}
    if args.database_url:
        results["runs"].append(run_load(args.database_url, *load))
        return results
    with tempfile.TemporaryDirectory(prefix="uavoran-bench-load-") as tmp:
        results["runs"].append(run_load(f"sqlite:///{Path(tmp) / 'sdl.sqlite3'}", *load))
    if args.postgres:
        with postgres_schema(args.postgres) as url:
            results["runs"].append(run_load(url, *load))
    return results


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
