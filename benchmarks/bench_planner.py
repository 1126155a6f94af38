"""Benchmark of the exact planner on a 2 x 2 km map with 10 m cells; prints JSON.

The map is standalone (no scenario module): smoothed random outage in [0, 1] plus a few
percent of no-fly cells. Reported: the cold first query (numba load or compile, lattice build,
search), the lattice build alone, warm query p50/p95 over random start/target pairs, and a
baseline in the same process, ``scipy.sparse.csgraph.dijkstra`` full single-source from the
same start without early exit, with the ratio baseline / planner. The costs of both are
cross-checked.

Run from the repository root, with the package installed (``pip install -e .``) or
``PYTHONPATH=.``: ``python benchmarks/bench_planner.py [--queries 50] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.sparse.csgraph import dijkstra

from uavoran.cost import TrajectoryCost
from uavoran.jsonio import strict_json
from uavoran.planner import Planner
from uavoran.radio.radiomap import RadioMap


def random_map(n_cells: int, cell_size_m: float, seed: int) -> RadioMap:
    """Smoothed random outage on ``n_cells x n_cells`` cells with ~5 % no-fly cells."""
    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.standard_normal((n_cells, n_cells)), sigma=8.0)
    outage = 1.0 / (1.0 + np.exp(-field / field.std() * 2.0))
    roofs = gaussian_filter(rng.standard_normal((n_cells, n_cells)), sigma=2.0)
    heights = np.where(roofs > np.quantile(roofs, 0.95), 150.0, 0.0)
    return RadioMap(
        sinr_db=np.zeros_like(outage),
        outage=outage,
        cell_size_m=cell_size_m,
        altitude_m=100.0,
        name=f"bench-{n_cells}x{n_cells}",
        building_height_m=heights,
    )


def percentile_ms(seconds: list[float], q: float) -> float:
    """The ``q``-th percentile of durations [s], in ms."""
    return float(np.percentile(np.asarray(seconds) * 1e3, q))


def main() -> None:
    """Run the benchmark and print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=50, help="random start/target pairs")
    parser.add_argument("--cells", type=int, default=200, help="map side [cells]")
    parser.add_argument("--cell-size-m", type=float, default=10.0, help="cell side [m]")
    parser.add_argument("--tolerance-m", type=float, default=30.0, help="goal tolerance [m]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    radio_map = random_map(args.cells, args.cell_size_m, args.seed)
    cost = TrajectoryCost()
    rng = np.random.default_rng(args.seed + 1)
    free = np.argwhere(~radio_map.nofly)
    starts = radio_map.to_xy(free[rng.integers(len(free), size=args.queries)])
    targets = radio_map.to_xy(free[rng.integers(len(free), size=args.queries)])

    planner = Planner(radio_map, step_m=10.0, cost=cost)
    t0 = time.perf_counter()
    planner.plan(starts[0], targets[0], args.tolerance_m)
    cold_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    lattice = Planner(radio_map, step_m=10.0, cost=cost).lattice(starts[0])
    build_s = time.perf_counter() - t0

    warm_s, plans = [], []
    for s, t in zip(starts, targets, strict=True):
        t0 = time.perf_counter()
        plans.append(planner.plan(s, t, args.tolerance_m))
        warm_s.append(time.perf_counter() - t0)

    t0 = time.perf_counter()
    graph = lattice.to_csgraph()
    csgraph_build_s = time.perf_counter() - t0
    nx = lattice.shape[1]
    base_s, max_diff = [], 0.0
    for s, t, plan in zip(starts, targets, plans, strict=True):
        b, a = lattice.node_of(s)
        t0 = time.perf_counter()
        dist = dijkstra(graph, indices=b * nx + a)
        base_s.append(time.perf_counter() - t0)
        goals = lattice.goal_nodes(s, t, args.tolerance_m)
        best = dist[goals[:, 0] * nx + goals[:, 1]].min() if goals.size else np.inf
        if np.isfinite(best) or plan.reached:
            max_diff = max(max_diff, abs(best - plan.cost))

    warm_p50 = percentile_ms(warm_s, 50)
    base_p50 = percentile_ms(base_s, 50)
    print(
        strict_json(
            {
                "benchmark": "planner",
                "map": {
                    "shape": list(radio_map.shape),
                    "cell_size_m": radio_map.cell_size_m,
                    "size_m": list(radio_map.size_m),
                    "nofly_fraction": float(radio_map.nofly.mean()),
                    "mean_outage": float(radio_map.outage.mean()),
                },
                "step_m": 10.0,
                "tolerance_m": args.tolerance_m,
                "cost": {"step_weight": cost.step_weight, "outage_weight": cost.outage_weight},
                "queries": args.queries,
                "reached": int(sum(p.reached for p in plans)),
                "mean_steps": float(np.mean([p.steps for p in plans if p.reached])),
                "cold_query_ms": cold_s * 1e3,
                "lattice_build_ms": build_s * 1e3,
                "warm_query_ms": {
                    "p50": warm_p50,
                    "p95": percentile_ms(warm_s, 95),
                    "max": percentile_ms(warm_s, 100),
                    "mean": float(np.mean(warm_s) * 1e3),
                },
                "baseline": {
                    "method": "scipy.sparse.csgraph.dijkstra, full single-source, no early exit",
                    "csgraph_build_ms": csgraph_build_s * 1e3,
                    "query_ms": {
                        "p50": base_p50,
                        "p95": percentile_ms(base_s, 95),
                        "mean": float(np.mean(base_s) * 1e3),
                    },
                    "ratio_p50_baseline_over_planner": base_p50 / warm_p50,
                    "max_abs_cost_difference": float(max_diff),
                },
                "machine": {
                    "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "python": platform.python_version(),
                    "cpu_count": os.cpu_count(),
                    "numpy": np.__version__,
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
