"""Greedy-policy evaluation against the exact planner on a fixed set of episodes.

The evaluation set is drawn once from its own seed (the same episodes for every run in a
scenario, so runs compare), and each episode's optimum comes from :class:`Planner`. A policy is
scored on the trajectory cost of paper eq. 1 (:class:`TrajectoryCost`: steps plus weighted
expected outage events over the cells entered; a refused move counts as a step in the cell
the UAV stayed in), never on the (shaped) training reward.

* ``success_rate``: fraction of episodes reaching the target within S_max.
* ``optimality_gap``: mean over the successful episodes of ``cost / optimal_cost - 1``;
  ``gap_p10_p50_p90``: its 10th, 50th and 90th percentiles (None without a successful one).
* where a gap comes from: ``mean_steps`` and ``mean_outage_events`` of the flights against
  ``mean_optimal_steps`` and ``mean_optimal_outage_events`` of the planner's routes (all over
  every episode with a finite optimum). A policy that takes fewer steps and more outage than
  the planner cuts through outage the optimum flies around.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.planner import Planner

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class EvaluationResult:
    """Scores of one evaluation."""

    success_rate: float
    optimality_gap: float
    mean_cost: float
    mean_optimal_cost: float
    mean_steps: float
    mean_outage_events: float
    mean_optimal_steps: float
    mean_optimal_outage_events: float
    gap_p10_p50_p90: list[float] | None

    def to_dict(self) -> dict[str, float]:
        """JSON-able form."""
        return dict(self.__dict__)


class EvaluationSet:
    """``n`` fixed episodes of a scenario (or a pool of cities) with their planner optima."""

    def __init__(self, env_config: EnvConfig, n: int = 200, seed: int = 12345):
        env_config = replace(env_config, exploring_start_fraction=0.0)
        self.env_config = env_config
        self.core = TrajectoryCore(env_config, n)
        self.cost = env_config.cost
        rng = np.random.default_rng(seed)
        self.cities, self.starts, self.targets = self.core.draw_episodes(rng, n)
        planners = [
            Planner(rm, step_m=env_config.step_m, cost=self.cost) for rm in self.core.radio_maps
        ]
        plans = [
            planners[c].plan(s, t, env_config.reach_tolerance_m)
            for c, s, t in zip(self.cities, self.starts, self.targets, strict=True)
        ]
        self.optimal_cost = np.array([p.cost for p in plans])
        self.optimal_paths = [p.path_xy_m for p in plans]
        self.optimal_steps = np.array([p.steps for p in plans])
        self.optimal_outage = np.array([p.outage_events for p in plans], dtype=np.float64)

    def evaluate(self, policy: Policy, record_paths: bool = False) -> tuple[EvaluationResult, list]:
        """Fly every episode greedily with ``policy`` (batched over all episodes at once)."""
        core, n = self.core, len(self.starts)
        core.reset(np.random.default_rng(0), np.arange(n), self.starts, self.targets, self.cities)
        active = np.ones(n, dtype=bool)
        reached = np.zeros(n, dtype=bool)
        steps = np.zeros(n)
        outage = np.zeros(n)
        paths = [[p.copy()] for p in self.starts] if record_paths else []
        while active.any():
            actions = policy(core.observe())
            before = core.pos.copy()
            out = core.step(actions)
            core.pos[~active] = before[~active]  # finished UAVs stay put
            steps += active
            outage += np.where(active, out["outage"], 0.0)
            if record_paths:
                for i in np.flatnonzero(active):
                    paths[i].append(core.pos[i].copy())
            reached |= active & out["reached"]
            active &= ~(out["terminated"] | out["truncated"])
        cost = self.cost.step_weight * steps + self.cost.outage_weight * outage
        finite = np.isfinite(self.optimal_cost)
        ok = reached & finite
        gaps = cost[ok] / self.optimal_cost[ok] - 1.0
        return EvaluationResult(
            success_rate=float(reached.mean()),
            optimality_gap=float(gaps.mean()) if ok.any() else float("inf"),
            mean_cost=float(cost[ok].mean()) if ok.any() else float("inf"),
            mean_optimal_cost=float(self.optimal_cost[finite].mean()),
            mean_steps=float(steps[finite].mean()),
            mean_outage_events=float(outage[finite].mean()),
            mean_optimal_steps=float(self.optimal_steps[finite].mean()),
            mean_optimal_outage_events=float(self.optimal_outage[finite].mean()),
            gap_p10_p50_p90=np.percentile(gaps, [10, 50, 90]).tolist() if ok.any() else None,
        ), [np.asarray(p) for p in paths]
