"""Benchmark of the Shared Data Layer over Zenoh, on SQLite and on PostgreSQL; prints JSON.

Everything runs in this process, as ``uavoran up`` runs it: a Zenoh router on a loopback
port, the SDL (client of the router) and a client session of the router.

- ``upload_1mb_model``: a 1 MB safetensors model (new content each time) uploaded on
  ``oran/v1/sdl/upload/models`` until its UploadAck is back: p50 / p95 / max [ms]; target
  p50 <= 50 ms. Also the ack of a retried (duplicate) upload.
- ``telemetry_ingest``: Telemetry published as fast as one publisher can (congestion control
  BLOCK, so nothing is dropped on the way), from the first put to the last row committed:
  messages/s and rows lost; target >= 5,000 messages/s, zero loss.

Run from the repository root: ``python benchmarks/bench_sdl.py [--uploads 30]
[--messages 20000] [--postgres URL]`` (``--postgres`` defaults to UAVORAN_TEST_POSTGRES_URL;
without one only SQLite is measured).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import zenoh
from safetensors.numpy import save
from sqlalchemy import create_engine, func, select, text
from sqlalchemy.engine import make_url

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.tables import TelemetryRow
from uavoran.jsonio import strict_json
from uavoran.wire import codec, keys
from uavoran.wire.messages import ModelArtifact, Telemetry
from uavoran.wire.query import sdl_answers, upload
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

UPLOAD_P50_TARGET_MS = 50.0
INGEST_TARGET_PER_S = 5_000.0


def free_endpoint() -> str:
    """A loopback TCP endpoint on a free port."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@contextmanager
def postgres_schema(url: str) -> Iterator[str]:
    """``url`` narrowed to a fresh schema, dropped afterwards."""
    base = make_url(url)
    schema = f"sdl_bench_{uuid.uuid4().hex[:8]}"
    admin = create_engine(base)
    with admin.begin() as connection:
        connection.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        narrowed = base.update_query_dict({"options": f"-csearch_path={schema}"})
        yield narrowed.render_as_string(hide_password=False)
    finally:
        with admin.begin() as connection:
            connection.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


def wait_reachable(client: zenoh.Session) -> None:
    """Until the SDL's queryables answer."""
    while not sdl_answers(client):
        pass


def bench_uploads(client: zenoh.Session, n: int) -> dict:
    """Upload + ack latency of ``n`` distinct 1 MB models, and of one retried upload."""
    rng = np.random.default_rng(0)
    models = [
        ModelArtifact(
            model_id=f"bench-{i}",
            scenario="base",
            safetensors=save({"w": rng.standard_normal(2**18).astype(np.float32)}),
            created_unix_ms=i,
        )
        for i in range(n + 1)
    ]
    upload(client, keys.UploadKind.MODELS, models[-1])  # warm-up
    latencies_ms = []
    for model in models[:n]:
        t0 = time.perf_counter()
        upload(client, keys.UploadKind.MODELS, model)
        latencies_ms.append((time.perf_counter() - t0) * 1e3)
    t0 = time.perf_counter()
    assert upload(client, keys.UploadKind.MODELS, models[0]).duplicate
    duplicate_ms = (time.perf_counter() - t0) * 1e3
    p50 = float(np.percentile(latencies_ms, 50))
    return {
        "uploads": n,
        "model_bytes": len(models[0].safetensors),
        "p50_ms": round(p50, 2),
        "p95_ms": round(float(np.percentile(latencies_ms, 95)), 2),
        "max_ms": round(max(latencies_ms), 2),
        "duplicate_retry_ms": round(duplicate_ms, 2),
        "target_p50_ms": UPLOAD_P50_TARGET_MS,
        "meets_target": p50 <= UPLOAD_P50_TARGET_MS,
    }


def bench_telemetry(sdl: SharedDataLayer, client: zenoh.Session, n: int) -> dict:
    """Publish ``n`` telemetry samples; rate until every row is committed, and rows lost."""
    payloads = [
        Telemetry(
            uav_id="bench", mission_id="bench", step=i, x_m=i * 10.0, y_m=5.0, sinr_db=3.0
        ).SerializeToString()
        for i in range(n)
    ]
    publisher = client.declare_publisher(
        keys.uav_telemetry("bench"),
        encoding=codec.encoding_of(Telemetry),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    while not publisher.matching_status.matching:
        time.sleep(0.01)
    written_before = sdl.telemetry.stats.written
    t0 = time.perf_counter()
    for payload in payloads:
        publisher.put(payload)
    publish_s = time.perf_counter() - t0
    deadline = time.monotonic() + 60
    while sdl.telemetry.stats.written - written_before < n and time.monotonic() < deadline:
        time.sleep(0.002)
    elapsed_s = time.perf_counter() - t0
    with sdl.sessions() as session:
        rows = session.scalar(
            select(func.count()).select_from(TelemetryRow).where(TelemetryRow.uav_id == "bench")
        )
    rate = rows / elapsed_s
    return {
        "messages": n,
        "rows": rows,
        "lost": n - rows,
        "publish_s": round(publish_s, 3),
        "ingest_s": round(elapsed_s, 3),
        "messages_per_s": round(rate),
        "batch_size": sdl.settings.telemetry_batch_size,
        "target_messages_per_s": INGEST_TARGET_PER_S,
        "meets_target": rate >= INGEST_TARGET_PER_S and rows == n,
    }


def run_backend(database_url: str, uploads: int, messages: int) -> dict:
    """Both benchmarks against one database."""
    endpoint = free_endpoint()
    router = open_session(ZenohSettings(zenoh_mode="router", zenoh_listen=[endpoint]))
    settings = SdlSettings(zenoh_connect=[endpoint], database_url=database_url)
    try:
        with SharedDataLayer(settings, rest=False) as sdl, open_session(settings) as client:
            wait_reachable(client)
            return {
                "upload_1mb_model": bench_uploads(client, uploads),
                "telemetry_ingest": bench_telemetry(sdl, client, messages),
            }
    finally:
        router.close()


def main() -> dict:
    """Run on SQLite, then on PostgreSQL when a URL is given."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uploads", type=int, default=30)
    parser.add_argument("--messages", type=int, default=20_000)
    parser.add_argument("--postgres", default=os.environ.get("UAVORAN_TEST_POSTGRES_URL"))
    args = parser.parse_args()
    results: dict = {"benchmark": "shared_data_layer", "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="uavoran-bench-sdl-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'sdl.sqlite3'}"
        results["sqlite"] = run_backend(url, args.uploads, args.messages)
    if args.postgres:
        with postgres_schema(args.postgres) as url:
            results["postgresql"] = run_backend(url, args.uploads, args.messages)
    return results


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
