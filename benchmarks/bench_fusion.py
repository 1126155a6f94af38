"""The twin's fusion cost and accuracy on a 3 km city: ``python benchmarks/bench_fusion.py
[--side-m 3000] [--cell-m 10] [--missions 30] [--seed 0]`` prints JSON.

A map error drawn from its prior (6 dB at 50 m, :mod:`uavoran.radio.map_error`) on a flat
given map of ``side-m`` x ``side-m`` at ``cell-m`` cells; ``--missions`` straight flights
between random points, one Rayleigh-faded sample per cell flown, added to the measured layer
one flight at a time, and the map fused after each (as the twin would before each mission).
Per fusion: CPU seconds (process time, both cores), the conjugate gradients' iterations, the
cells observed, and the map error's RMSE [dB] on the cells flown so far, given and fused.
Target: <= 1 s of CPU per fusion on 2 cores for a 3 km city. The speed index (torch
updates/s, measured in the same run) stands beside the seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.jsonio import strict_json
from uavoran.radio.fusion import RAYLEIGH_DB_MEAN, MeasuredLayer, fuse, residuals_db
from uavoran.radio.map_error import exponential_field
from uavoran.radio.radiomap import RadioMap
from uavoran.speed import speed_index

SIGMA_DB, CORR_M = 6.0, 50.0
TARGET_CPU_S = 1.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side-m", type=float, default=3000.0)
    parser.add_argument("--cell-m", type=float, default=10.0)
    parser.add_argument("--missions", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    speed = speed_index()
    n = round(args.side_m / args.cell_m)
    rng = np.random.default_rng(args.seed)
    given = RadioMap(np.full((n, n), 10.0), np.full((n, n), 0.2), args.cell_m, name="bench")
    truth = SIGMA_DB * exponential_field(given.shape, args.cell_m, CORR_M, rng)
    layer = MeasuredLayer.empty(given.shape)
    rows = []
    for mission in range(1, args.missions + 1):
        a, b = rng.uniform(0, n - 1, size=(2, 2))
        t = np.linspace(0.0, 1.0, int(np.abs(b - a).max()) + 1)[:, None]
        cells = np.unique(np.rint(a + t * (b - a)).astype(int), axis=0)
        fading = 10 * np.log10(rng.exponential(size=len(cells)))
        at = tuple(cells.T)
        measured = given.sinr_db[at] + truth[at] + fading
        layer.add(cells, residuals_db(measured, given.sinr_db[at], RAYLEIGH_DB_MEAN))
        t0 = time.process_time()
        fused = fuse(given, layer, SIGMA_DB, CORR_M)
        cpu_s = time.process_time() - t0
        flown = layer.count > 0
        rows.append(
            {
                "mission": mission,
                "cpu_s": round(cpu_s, 3),
                "cg_iterations": fused.cg_iterations,
                "cells_observed": fused.cells_observed,
                "rmse_given_db": round(float(np.sqrt(np.mean(truth[flown] ** 2))), 3),
                "rmse_fused_db": round(
                    float(np.sqrt(np.mean((fused.error_db - truth)[flown] ** 2))), 3
                ),
                "std_flown_db": round(float(fused.std_db[flown].mean()), 3),
            }
        )
    worst = max(r["cpu_s"] for r in rows)
    print(
        strict_json(
            {
                "benchmark": "fusion",
                "machine": machine(),
                "speed_index_updates_per_s": round(speed, 1),
                "grid": [n, n],
                "cell_m": args.cell_m,
                "map_error": {"db": SIGMA_DB, "corr_m": CORR_M},
                "missions": args.missions,
                "cpu_s_max": worst,
                "cpu_s_median": float(np.median([r["cpu_s"] for r in rows])),
                "target_cpu_s": TARGET_CPU_S,
                "met": worst <= TARGET_CPU_S,
                "per_mission": rows,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
