"""Benchmark of the xApp serving the planning generalist to UAVs flying missions; prints JSON.

This process runs a Zenoh router on a loopback port, the SDL (SQLite in a temporary
directory, the shipped generalist and a flat model uploaded) and the xApp. The UAVs run in a
second process, as they are other machines: one thread per UAV, each flying missions in a city
along the route a UAV flies (the exact planner's, from a random launch point to a random
target), one request per step at ``--pace-hz`` (default 2: a UAV stepping every 500 ms), as
``ActionRequest`` s carrying the UAV's state (position, target, last move). A UAV at the end of
its route starts the next mission, with a new target. The xApp plans each (map, target) once,
on the mission's first request, and answers the rest from that Q table.

- ``planning``: 100 UAVs (``--uavs``) at 2 Hz for ``--seconds`` (default 20): the round trip
  at the UAV and the xApp's own ``latency_us``, p50 / p99 [ms], over every request, over the
  first request of each mission (the Q table is built then) and over the rest.
- ``flat_baseline``: the same UAVs and pace, in the same process, asking for a flat model's
  action (an observation vector of 250 floats): the xApp's earlier service, for the ratios.
- ``table_build_ms``: one Q table of the city's map for one target, median [ms], in this
  thread; ``speed_index_updates_per_s``: the machine's speed in the same run.
- ``errors`` (no reply within 10 s included) per measurement: zero expected.

Target: the xApp keeps p99 <= 5 ms at 100 UAVs x 2 Hz.

Run from the repository root: ``python benchmarks/bench_xapp_planning.py [--city env1]
[--uavs 100] [--pace-hz 2] [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import threading
import time
from collections import Counter
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine
from bench_xapp import (
    OBS_DIM,
    THREADS_PER_CONNECTION,
    _pct,
    bench_model,
    free_endpoint,
    start_offset,
    wait_answering,
)

from uavoran.jsonio import strict_json

P99_TARGET_MS = 5.0
MISSIONS_PER_UAV = 8
"""Routes drawn per UAV (flown in turn; a UAV that ends them all starts again)."""


def routes(city: str, uavs: int, seed: int = 0) -> list[list[dict]]:
    """Per UAV, :data:`MISSIONS_PER_UAV` missions: the planner's route from a launch point to a
    target of ``city``, as the states a UAV sends along it."""
    from uavoran.env.presets import training_env_config
    from uavoran.env.scenarios import get_scenario
    from uavoran.planner import Planner

    env = training_env_config(city, observation="map")
    scenario = get_scenario(city)
    radio_map = scenario.radio_map()
    from uavoran.env.core import TrajectoryCore

    sampler = TrajectoryCore(env, 1).sampler
    planner = Planner(radio_map, step_m=env.step_m, cost=env.cost)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(uavs):
        missions = []
        while len(missions) < MISSIONS_PER_UAV:
            start = sampler.starts_m[rng.integers(len(sampler.starts_m))]
            target = sampler.candidates_m[rng.integers(len(sampler.candidates_m))]
            plan = planner.plan(start, target, env.reach_tolerance_m)
            path = np.asarray(plan.path_xy_m)
            if len(path) < 2:
                continue
            moves = moves_along(path, env.step_m)
            missions.append(
                {
                    "positions": path[:-1].tolist(),
                    "last_moves": [-1, *moves[:-1]],
                    "target": [float(target[0]), float(target[1])],
                    "tolerance_m": env.reach_tolerance_m,
                }
            )
        out.append(missions)
    return out


def moves_along(path: np.ndarray, step_m: float) -> list[int]:
    """The move (0..3, :data:`uavoran.lattice.MOVES`) of each step of a lattice path."""
    from uavoran.lattice import MOVES

    steps = np.diff(path, axis=0) / step_m
    return [int(np.argmin(np.abs(MOVES - s).sum(axis=1))) for s in steps]


# --- the UAV process ---------------------------------------------------------------------


def uav_process(conn: Connection, endpoint: str) -> None:
    """Serve jobs received on ``conn`` until None arrives; send back each result."""
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    sessions: list = []
    try:
        while (job := conn.recv()) is not None:
            needed = -(-job["uavs"] // THREADS_PER_CONNECTION)
            while len(sessions) < needed:
                sessions.append(open_session(ZenohSettings(zenoh_connect=[endpoint])))
            conn.send(fly(job, sessions))
    finally:
        for session in sessions:
            session.close()


def fly(job: dict, sessions: list) -> dict:
    """``job["uavs"]`` threads flying their missions (or, ``flat``, asking with a fixed
    observation vector) at ``job["pace_hz"]`` for ``job["seconds"]``; latency figures."""
    from uavoran.wire import keys
    from uavoran.wire.errors import WireError
    from uavoran.wire.messages import ActionReply, ActionRequest
    from uavoran.wire.query import request

    n, period = job["uavs"], 1.0 / job["pace_hz"]
    flat = job["kind"] == "flat"
    observations = np.random.default_rng(0).random((n, OBS_DIM), dtype=np.float32).tolist()
    samples: list[list[tuple[bool, float, float]]] = [[] for _ in range(n)]  # (first, rtt, xapp)
    errors = [0] * n
    error_kinds: Counter[str] = Counter()
    missions = [0] * n
    start = threading.Barrier(n + 1)

    def uav(i: int) -> None:
        session = sessions[i // THREADS_PER_CONNECTION]
        message = ActionRequest(uav_id=f"uav-{i}", scenario=job["city"], deadline_ms=50)
        if flat:
            message.scenario = "base"
            message.observation.extend(observations[i])
        plan = job["routes"][i] if not flat else []
        start.wait()
        t_end = time.perf_counter() + job["seconds"]
        t_next = time.perf_counter() + start_offset(i, period)
        m, k = 0, 0
        while (now := time.perf_counter()) < t_end:
            if now < t_next:
                time.sleep(t_next - now)
            t_next += period
            first = False
            if not flat:
                route = plan[m % len(plan)]
                first = k == 0
                state = message.state
                state.position.x_m, state.position.y_m = route["positions"][k]
                state.target.x_m, state.target.y_m = route["target"]
                state.last_move = route["last_moves"][k]
                state.reach_tolerance_m = route["tolerance_m"]
                k += 1
                if k == len(route["positions"]):
                    m, k = m + 1, 0
                    missions[i] += 1
            t0 = time.perf_counter()
            try:
                answer = request(session, keys.xapp_action(), ActionReply, message)
            except WireError as exc:
                errors[i] += 1
                error_kinds[f"{type(exc).__name__}: {exc}"[:200]] += 1
                continue
            samples[i].append((first, time.perf_counter() - t0, answer.latency_us / 1e3))

    threads = [threading.Thread(target=uav, args=(i,), daemon=True) for i in range(n)]
    for thread in threads:
        thread.start()
    start.wait()
    for thread in threads:
        thread.join()
    rows = np.array([s for per in samples for s in per], dtype=float).reshape(-1, 3)
    first = rows[:, 0] > 0

    def figures(selected: np.ndarray) -> dict:
        return {
            "requests": int(selected.sum()),
            "round_trip_p50_ms": _pct(rows[selected, 1] * 1e3, 50),
            "round_trip_p99_ms": _pct(rows[selected, 1] * 1e3, 99),
            "xapp_latency_p50_ms": _pct(rows[selected, 2], 50),
            "xapp_latency_p99_ms": _pct(rows[selected, 2], 99),
        }

    out = {
        "kind": job["kind"],
        "uavs": n,
        "pace_hz": job["pace_hz"],
        "seconds": job["seconds"],
        "errors": sum(errors),
        "error_kinds": dict(error_kinds),
        "all": figures(np.ones(len(rows), dtype=bool)),
    }
    if not flat:
        out |= {
            "missions_finished": sum(missions),
            "first_request_of_a_mission": figures(first),
            "later_requests": figures(~first),
        }
    return out


# --- this process: router, SDL, xApp -------------------------------------------------------


def table_build_ms(city: str, repeats: int = 20) -> float:
    """Median time to plan one (map, target) of ``city`` into its Q table [ms]."""
    from uavoran.env.core import TrajectoryCore
    from uavoran.env.map_observation import MapObserver
    from uavoran.env.presets import training_env_config
    from uavoran.model.generalist import load_model_ref
    from uavoran.model.planning import PlanningPolicy

    policy = PlanningPolicy.of(load_model_ref("generalist"))
    core = TrajectoryCore(training_env_config(city, observation="map"), repeats)
    core.reset(np.random.default_rng(0), np.arange(repeats))
    obs = MapObserver(core).observe()
    times = []
    for m in range(len(obs.keys)):
        t0 = time.perf_counter()
        policy.table(obs, m)
        times.append(time.perf_counter() - t0)
    return round(float(np.median(times)) * 1e3, 2)


def main() -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default="env1", help="the missions' city (env1: 2 km x 2 km)")
    parser.add_argument("--uavs", type=int, default=100)
    parser.add_argument("--pace-hz", type=float, default=2.0, help="requests per UAV [1/s]")
    parser.add_argument("--seconds", type=float, default=20.0, help="per measurement [s]")
    args = parser.parse_args()

    from services.near_rt_ric.app import NearRtRic
    from services.near_rt_ric.settings import XappSettings
    from services.shared_data_layer.app import SharedDataLayer
    from services.shared_data_layer.settings import SdlSettings
    from uavoran.model.generalist import load_model_ref
    from uavoran.model.wire import model_artifact
    from uavoran.speed import speed_index
    from uavoran.wire import keys
    from uavoran.wire.messages import ActionReply, ActionRequest, ModelArtifact
    from uavoran.wire.query import upload
    from uavoran.wire.session import open_session
    from uavoran.wire.settings import ZenohSettings

    speed = speed_index()
    generalist = load_model_ref("generalist")
    generalist.scenario = args.city  # the latest model of the missions' city
    flat = bench_model()
    plans = routes(args.city, args.uavs)
    jobs = [
        {"kind": kind, "uavs": args.uavs, "pace_hz": args.pace_hz, "seconds": args.seconds,
         "city": args.city, "routes": plans}
        for kind in ("planning", "flat")
    ]  # fmt: skip
    ctx = mp.get_context("spawn")
    endpoint = free_endpoint()
    router = open_session(ZenohSettings(zenoh_mode="router", zenoh_listen=[endpoint]))
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix="uavoran-bench-xapp-planning-") as tmp:
            settings = SdlSettings(
                zenoh_connect=[endpoint], database_url=f"sqlite:///{Path(tmp) / 'sdl.sqlite3'}"
            )
            with SharedDataLayer(settings, rest=False), open_session(settings) as client:
                wait_answering(client, keys.sdl_model_latest(weights=False), ModelArtifact)
                upload(client, keys.UploadKind.MODELS, model_artifact(generalist))
                upload(client, keys.UploadKind.MODELS, model_artifact(flat))
                xapp_settings = XappSettings(zenoh_connect=[endpoint], xapp_port=0)
                with NearRtRic(xapp_settings, rest=False):
                    probe = ActionRequest(scenario="probe")
                    wait_answering(client, keys.xapp_action(), ActionReply, probe)
                    ours, theirs = ctx.Pipe()
                    uavs = ctx.Process(target=uav_process, args=(theirs, endpoint), daemon=True)
                    uavs.start()
                    try:
                        for job in jobs:
                            ours.send(job)
                            results.append(ours.recv())
                    finally:
                        ours.send(None)
                        uavs.join()
    finally:
        router.close()
    planning, baseline = results
    worst = planning["all"]["round_trip_p99_ms"]
    return {
        "benchmark": "near_rt_ric_xapp_planning",
        "machine": machine(),
        "speed_index_updates_per_s": round(speed),
        "model": {"id": generalist.model_id, "kind": "planning"},
        "city": args.city,
        "table_build_ms": table_build_ms(args.city),
        "planning": planning,
        "flat_baseline": baseline,
        "ratio_planning_vs_flat_round_trip_p99": (
            round(worst / baseline["all"]["round_trip_p99_ms"], 2)
            if baseline["all"]["round_trip_p99_ms"]
            else None
        ),
        "target": {
            "round_trip_p99_ms": P99_TARGET_MS,
            "worst": worst,
            "met": worst <= P99_TARGET_MS,
        },
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
