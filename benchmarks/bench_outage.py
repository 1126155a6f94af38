"""Telemetry through an outage of the SDL or the Zenoh router; prints JSON.

The launcher runs the whole system (one UAV, a tiny bootstrap). The UAV flies one mission on
``base``; after 20 steps the SDL is SIGKILLed and restarted ``--down-s`` later, or the router
is closed for that long. Reported: the samples the UAV sent (steps + 1, from the stored
result), the steps the SDL stored, lost and duplicated, and the SDL's telemetry counters. The
CI versions (3 s and 2 s) are ``tests/system/test_faults.py``; this runs the long ones.

Run from the repository root: ``python benchmarks/bench_outage.py --fault sdl --down-s 30
--step-ms 100`` (10 Hz: the 600-sample cache holds 60 s) or ``--fault router --down-s 20``
(20 Hz by default: 30 s of cache).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine

from services.launcher import System
from tests.support.system import FAST_STEP_MS, fly_through, router_down, sdl_down, small_system
from uavoran.speed import speed_index


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fault", choices=("sdl", "router"), default="sdl")
    parser.add_argument("--down-s", type=float, default=30.0, help="how long it is down [s]")
    parser.add_argument("--step-ms", type=int, default=FAST_STEP_MS, help="a flight step [ms]")
    args = parser.parse_args()
    speed_before = speed_index()
    lines: list[str] = []
    fault = sdl_down if args.fault == "sdl" else router_down
    with tempfile.TemporaryDirectory() as data_dir:
        config = small_system(Path(data_dir), UAVORAN_UAV_STEP_INTERVAL_MS=str(args.step_ms))
        with System(config, out=lines.append) as system:
            flight = fly_through(system, fault(args.down_s), lines)
    counts = Counter(flight.stored)
    report = {
        "machine": machine(),
        "speed_index_updates_per_s": {"before": speed_before, "after": speed_index()},
        "fault": args.fault,
        "down_s": args.down_s,
        "step_ms": args.step_ms,
        "sent": flight.sent,
        "stored": len(counts),
        "lost": flight.sent - len(counts),
        "duplicated": sum(n - 1 for n in counts.values()),
        "sdl_telemetry": flight.health["telemetry"],
    }
    print(json.dumps(report, indent=2))
    sys.exit(0 if report["lost"] == 0 and report["duplicated"] == 0 else 1)


if __name__ == "__main__":
    main()
