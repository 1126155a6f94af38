"""Benchmark of the Near-RT RIC xApp over Zenoh and REST, batched and not; prints JSON.

This process runs what the xApp needs, as on one machine: a Zenoh router on a loopback port,
the SDL (SQLite in a temporary directory, one model uploaded) and the xApp (REST on a free
port). The UAVs run in a second process, as they are other machines (in this process they
would share the xApp's interpreter lock): one thread per UAV, each its own request loop, one
Zenoh session or one HTTP connection per thread group.

- ``closed_loop``: each UAV asks again as soon as it has its answer, over Zenoh and over
  REST, at 1, 10 and 100 UAVs: round trip at the UAV p50 / p99 [ms], the xApp's own
  ``latency_us`` p50 / p99 [ms], actions/s. Targets: Zenoh p99 <= 5 ms, REST p99 <= 10 ms,
  >= 2,000 actions/s over Zenoh at 100 UAVs.
- ``paced``: 100 UAVs asking at a fixed rate each (``--pace-hz``, default 10: a UAV stepping
  ten times a second), the latency at that offered load.
- every figure twice: batched (``xapp_max_batch=256``) and the baseline, one forward pass
  per request (``xapp_max_batch=1``), in this same process; ``speedup`` holds the ratios.
- ``errors`` and ``timeouts`` (no reply within 10 s; counted among the errors) per
  measurement (``error_kinds``: how many of each exception and message), ``errors_total``
  and ``timeouts_total`` over all of them: zero expected.
- ``forward_pass_ms_by_batch``: one ``GreedyPolicy.q_values`` call at 1, 10, 100 and 256
  observations, median [ms]: what batching saves.

With back-to-back UAVs the latency is queueing: by Little's law the mean round trip is
``UAVs / actions per second``, so p99 <= 5 ms at 100 UAVs would need > 20,000 actions/s.

Run from the repository root: ``python benchmarks/bench_xapp.py [--seconds 3]
[--uavs 1,10,100] [--pace-hz 10]``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported where used: the UAV process never loads torch
    import zenoh
    from google.protobuf.message import Message

    from uavoran.model.checkpoint import SavedModel

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.jsonio import strict_json

ZENOH_P99_TARGET_MS = 5.0
REST_P99_TARGET_MS = 10.0
THROUGHPUT_TARGET_PER_S = 2_000.0
OBS_DIM = 250
THREADS_PER_CONNECTION = 10
"""UAV threads sharing one Zenoh session (the REST UAVs have a connection each)."""


@dataclass(frozen=True)
class Job:
    """One measurement, run by the UAV process."""

    transport: str  # "zenoh" or "rest"
    uavs: int
    seconds: float
    pace_hz: float | None  # None: back to back


def free_endpoint() -> str:
    """A loopback TCP endpoint on a free port."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


# --- the UAV process ---------------------------------------------------------------------


def uav_process(conn: Connection, endpoint: str, url: str) -> None:
    """Serve :class:`Job` s received on ``conn`` until None arrives; send back each result."""
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    sessions: list[zenoh.Session] = []
    try:
        while (job := conn.recv()) is not None:
            needed = -(-job.uavs // THREADS_PER_CONNECTION)
            while len(sessions) < needed:
                sessions.append(open_session(ZenohSettings(zenoh_connect=[endpoint])))
            conn.send(run_uavs(job, sessions, url))
    finally:
        for session in sessions:
            session.close()


def run_uavs(job: Job, sessions: list[zenoh.Session], url: str) -> dict:
    """``job.uavs`` threads asking for actions for ``job.seconds``; latency figures."""
    import httpx

    from uavoran.wire import keys
    from uavoran.wire.errors import ReplyTimeout, WireError
    from uavoran.wire.messages import ActionReply, ActionRequest
    from uavoran.wire.query import request

    rng = np.random.default_rng(0)
    observations = rng.random((job.uavs, OBS_DIM), dtype=np.float32).tolist()
    round_trips: list[list[float]] = [[] for _ in range(job.uavs)]
    served: list[list[int]] = [[] for _ in range(job.uavs)]
    errors = [0] * job.uavs  # timeouts included
    timeouts = [0] * job.uavs
    error_kinds: Counter[str] = Counter()
    start = threading.Barrier(job.uavs + 1)
    period = None if job.pace_hz is None else 1.0 / job.pace_hz

    def uav(i: int) -> None:
        if job.transport == "zenoh":
            session = sessions[i // THREADS_PER_CONNECTION]
            message = ActionRequest(
                uav_id=f"uav-{i}", scenario="base", observation=observations[i], deadline_ms=50
            )

            def ask() -> int:
                return request(session, keys.xapp_action(), ActionReply, message).latency_us

        else:
            http = httpx.Client(timeout=30)
            body = {"uav_id": f"uav-{i}", "scenario": "base", "observation": observations[i]}

            def ask() -> int:
                response = http.post(url, json=body)
                response.raise_for_status()
                return response.json()["latency_us"]

        for _ in range(3):  # warm-up: connection, first batches
            ask()
        start.wait()
        t_end = time.perf_counter() + job.seconds
        t_next = time.perf_counter() + (0 if period is None else start_offset(i, period))
        while (now := time.perf_counter()) < t_end:
            if period is not None:
                if now < t_next:
                    time.sleep(t_next - now)
                t_next += period
            t0 = time.perf_counter()
            try:
                served[i].append(ask())
            except (WireError, httpx.HTTPError) as exc:
                errors[i] += 1
                timeouts[i] += isinstance(exc, ReplyTimeout | httpx.TimeoutException)
                error_kinds[f"{type(exc).__name__}: {exc}"[:200]] += 1
                continue
            round_trips[i].append(time.perf_counter() - t0)
        if job.transport == "rest":
            http.close()

    threads = [threading.Thread(target=uav, args=(i,), daemon=True) for i in range(job.uavs)]
    for thread in threads:
        thread.start()
    start.wait()
    t0, cpu0 = time.perf_counter(), time.process_time()
    for thread in threads:
        thread.join()
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    rtt_ms = np.concatenate([np.asarray(r, float) for r in round_trips]) * 1e3
    xapp_ms = np.concatenate([np.asarray(s, float) for s in served]) / 1e3
    return {
        "transport": job.transport,
        "uavs": job.uavs,
        "pace_hz": job.pace_hz,
        "actions": len(rtt_ms),
        "errors": sum(errors),
        "timeouts": sum(timeouts),
        "error_kinds": dict(error_kinds),
        "actions_per_s": round(len(rtt_ms) / elapsed),
        "round_trip_p50_ms": _pct(rtt_ms, 50),
        "round_trip_p99_ms": _pct(rtt_ms, 99),
        "xapp_latency_p50_ms": _pct(xapp_ms, 50),
        "xapp_latency_p99_ms": _pct(xapp_ms, 99),
        "uav_process_cpu_us_per_action": round(cpu / max(len(rtt_ms), 1) * 1e6),
    }


def start_offset(i: int, period: float) -> float:
    """A start offset within one period, so that paced UAVs do not ask in lockstep."""
    return (i * 0.6180339887 % 1.0) * period


def _pct(values: np.ndarray, q: float) -> float | None:
    return round(float(np.percentile(values, q)), 3) if len(values) else None


# --- this process: router, SDL, xApp -------------------------------------------------------


def bench_model() -> SavedModel:
    """A model of the default config with perturbed weights (no training needed)."""
    import torch

    from uavoran.agent.config import model_spec
    from uavoran.agent.transfer import default_config
    from uavoran.model.checkpoint import SavedModel, new_model_id
    from uavoran.model.network import build_network

    config = default_config("base")
    torch.manual_seed(0)
    spec = model_spec(config, OBS_DIM, 4)
    network = build_network(spec)
    with torch.no_grad():
        for parameter in network.parameters():
            parameter.add_(0.05 * torch.randn_like(parameter))
    state = {k: v.clone() for k, v in network.state_dict().items()}
    return SavedModel(
        state, new_model_id("base", state), "base", None, spec, config.to_dict(), {},
    )  # fmt: skip


def forward_pass_ms(model: SavedModel, batches: tuple[int, ...] = (1, 10, 100, 256)) -> dict:
    """Median time of one ``GreedyPolicy.q_values`` call per batch size [ms], in this thread."""
    from uavoran.model.policy import GreedyPolicy

    policy = GreedyPolicy(model)
    rng = np.random.default_rng(1)
    times = {}
    for batch in batches:
        obs = rng.random((batch, OBS_DIM), dtype=np.float32)
        samples = []
        for _ in range(200):
            t0 = time.perf_counter()
            policy.q_values(obs)
            samples.append(time.perf_counter() - t0)
        times[str(batch)] = round(float(np.median(samples[20:])) * 1e3, 3)
    return times


def wait_answering(
    client: zenoh.Session, selector: str, reply_type: type[Message], message: Message | None = None
) -> None:
    """Until the queryable of ``selector`` answers (an error reply counts)."""
    from uavoran.wire.query import answers

    while not answers(client, selector, reply_type, message):
        pass


def bench_mode(endpoint: str, max_batch: int, jobs: list[Job], ctx: mp.context.BaseContext) -> list:
    """Start an xApp taking up to ``max_batch`` requests per pass; run ``jobs`` against it."""
    from services.near_rt_ric.app import NearRtRic
    from services.near_rt_ric.settings import XappSettings
    from uavoran.wire import keys
    from uavoran.wire.messages import ActionReply, ActionRequest
    from uavoran.wire.session import open_session

    settings = XappSettings(zenoh_connect=[endpoint], xapp_port=0, xapp_max_batch=max_batch)
    with NearRtRic(settings) as xapp, open_session(settings) as client:
        wait_answering(client, keys.xapp_action(), ActionReply, ActionRequest(scenario="probe"))
        url = f"http://127.0.0.1:{xapp.rest_port}/v1/action"
        ours, theirs = ctx.Pipe()
        uavs = ctx.Process(target=uav_process, args=(theirs, endpoint, url), daemon=True)
        uavs.start()
        results = []
        try:
            for job in jobs:
                ours.send(job)
                results.append({"max_batch": max_batch, **ours.recv()})
        finally:
            ours.send(None)
            uavs.join()
    return results


def summary(batched: list[dict], baseline: list[dict]) -> dict:
    """Targets met or not, and the ratios of batched to unbatched figures."""
    by_key = {(r["transport"], r["uavs"], r["pace_hz"]): r for r in baseline}
    speedup = {}
    for r in batched:
        base = by_key[(r["transport"], r["uavs"], r["pace_hz"])]
        name = f"{r['transport']}_{r['uavs']}_uavs" + (
            f"_at_{r['pace_hz']:g}_hz" if r["pace_hz"] else ""
        )
        speedup[name] = {
            "actions_per_s": round(r["actions_per_s"] / base["actions_per_s"], 2),
            "round_trip_p99": round(base["round_trip_p99_ms"] / r["round_trip_p99_ms"], 2),
        }
    closed = [r for r in batched if r["pace_hz"] is None]
    worst_p99 = {
        t: max(r["round_trip_p99_ms"] for r in closed if r["transport"] == t)
        for t in ("zenoh", "rest")
    }
    zenoh_100 = max((r for r in closed if r["transport"] == "zenoh"), key=lambda r: r["uavs"])
    measured = batched + baseline
    return {
        "errors_total": sum(r["errors"] for r in measured),
        "timeouts_total": sum(r["timeouts"] for r in measured),
        "speedup_batched_vs_unbatched": speedup,
        "targets": {
            "zenoh_p99_ms": {"target": ZENOH_P99_TARGET_MS, "worst": worst_p99["zenoh"],
                             "met": worst_p99["zenoh"] <= ZENOH_P99_TARGET_MS},
            "rest_p99_ms": {"target": REST_P99_TARGET_MS, "worst": worst_p99["rest"],
                            "met": worst_p99["rest"] <= REST_P99_TARGET_MS},
            "zenoh_actions_per_s": {"target": THROUGHPUT_TARGET_PER_S, "uavs": zenoh_100["uavs"],
                                    "reached": zenoh_100["actions_per_s"],
                                    "met": zenoh_100["actions_per_s"] >= THROUGHPUT_TARGET_PER_S},
        },
    }  # fmt: skip


def main() -> dict:
    """Batched and unbatched xApps against the same SDL and router."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement [s]")
    parser.add_argument("--uavs", default="1,10,100", help="comma-separated UAV counts")
    parser.add_argument("--pace-hz", type=float, default=10.0, help="paced requests per UAV [1/s]")
    args = parser.parse_args()
    counts = [int(n) for n in args.uavs.split(",")]
    jobs = [Job(t, n, args.seconds, None) for t in ("zenoh", "rest") for n in counts]
    jobs += [Job(t, max(counts), args.seconds, args.pace_hz) for t in ("zenoh", "rest")]

    from services.shared_data_layer.app import SharedDataLayer
    from services.shared_data_layer.settings import SdlSettings
    from uavoran.model.wire import model_artifact
    from uavoran.wire import keys
    from uavoran.wire.messages import ModelArtifact
    from uavoran.wire.query import upload
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    ctx = mp.get_context("spawn")
    endpoint = free_endpoint()
    router = open_session(ZenohSettings(zenoh_mode="router", zenoh_listen=[endpoint]))
    try:
        with tempfile.TemporaryDirectory(prefix="uavoran-bench-xapp-") as tmp:
            settings = SdlSettings(
                zenoh_connect=[endpoint], database_url=f"sqlite:///{Path(tmp) / 'sdl.sqlite3'}"
            )
            with SharedDataLayer(settings, rest=False), open_session(settings) as client:
                wait_answering(client, keys.sdl_model_latest(weights=False), ModelArtifact)
                model = bench_model()
                upload(client, keys.UploadKind.MODELS, model_artifact(model))
                batched = bench_mode(endpoint, 256, jobs, ctx)
                baseline = bench_mode(endpoint, 1, jobs, ctx)
    finally:
        router.close()
    return {
        "benchmark": "near_rt_ric_xapp",
        "machine": machine(),
        "model": {"id": model.model_id, "obs_dim": OBS_DIM, "hidden": list(model.hidden)},
        "forward_pass_ms_by_batch": forward_pass_ms(model),
        "seconds_per_measurement": args.seconds,
        "batched": batched,
        "unbatched_baseline": baseline,
        **summary(batched, baseline),
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
