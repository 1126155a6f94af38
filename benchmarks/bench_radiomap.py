"""Benchmark: generating the ``base`` radio map (201 x 201 points, 21 sectors, 1000 fading
samples per point). Target: at most 2 s on 2 cores.

Baseline in the same process: the same Monte Carlo written as plain vectorised numpy
(chunked ``(points, samples, sectors)`` arrays), timed on a subset of points and scaled.
Run: ``python benchmarks/bench_radiomap.py``; prints JSON.
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.env.scenarios import get_scenario
from uavoran.jsonio import strict_json
from uavoran.radio.channel import fading_power_gains
from uavoran.radio.simulated import simulate_radiomap


def numpy_outage(power, los, rician, rayleigh, threshold):
    """Plain numpy Monte Carlo of the same estimator, for the baseline."""
    inst = power[:, None, :] * np.where(los[:, None, :], rician[None], rayleigh[None])
    total = inst.sum(axis=2, keepdims=True)
    counts = (inst * (1 + threshold) < threshold * total).mean(axis=1)
    return counts.min(axis=1)


def main(repeats: int = 5) -> dict:
    spec = get_scenario("base").simulated
    t0 = time.perf_counter()
    simulate_radiomap(spec, 0, name="base")  # numba compile or cache load
    first_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rm = simulate_radiomap(spec, 0, name="base")
        times.append(time.perf_counter() - t0)
    # baseline: plain numpy on 2000 points, scaled to the whole grid
    rng = np.random.default_rng(0)
    n_points = 2000
    power = rng.exponential(1.0, (n_points, 21))
    los = rng.random((n_points, 21)) < 0.1
    rician, rayleigh = fading_power_gains(1000, 21, 15.0, rng)
    t0 = time.perf_counter()
    for chunk in range(0, n_points, 200):
        numpy_outage(power[chunk : chunk + 200], los[chunk : chunk + 200], rician, rayleigh, 1.0)
    numpy_full_s = (time.perf_counter() - t0) * rm.outage.size / n_points
    best = min(times)
    return {
        "benchmark": "radiomap_base",
        "grid": list(rm.shape),
        "sectors": 21,
        "fading_samples": spec.channel.fading_samples,
        "first_call_s": round(first_s, 3),
        "warm_s": {"min": round(best, 3), "median": round(float(np.median(times)), 3)},
        "target_s": 2.0,
        "meets_target": bool(np.median(times) <= 2.0),
        "baseline_numpy_monte_carlo_s_estimated": round(numpy_full_s, 3),
        "speedup_vs_numpy": round(numpy_full_s / best, 1),
        "machine": machine(),
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
