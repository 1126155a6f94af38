"""Greedy-policy evaluation against the exact planner on a fixed set of episodes.

The evaluation set is drawn once from its own seed (the same episodes for every run in a
scenario, so runs compare), and each episode's optimum comes from :class:`Planner` on the
**true** map (the oracle: the env's map error applied to the map the UAV is given, see
:mod:`uavoran.radio.map_error`; without a map error the two maps are one). A policy is
scored on the trajectory cost of paper eq. 1 (:class:`TrajectoryCost`: steps plus weighted
expected outage events over the cells entered, on the true map; a refused move counts as a
step in the cell the UAV stayed in), never on the (shaped) training reward.

* ``success_rate``: fraction of episodes reaching the target within S_max.
* ``optimality_gap``: mean over every episode with a finite optimum of
  ``charged_cost / optimal_cost - 1``. A successful episode's charged cost is the cost it
  flew. A failed one (S_max reached first) is charged the cost it flew plus the oracle's
  optimal cost-to-go from where it stopped, on the true map: the cheapest way the flight
  could still have ended, so a failure costs at least what finishing optimally would have,
  and more the further it strayed. ``gap_p10_p50_p90``: the 10th, 50th and 90th percentiles
  of the same gaps (None without a finite optimum).
* ``optimality_gap_successful``: the mean of ``cost / optimal_cost - 1`` over the successful
  episodes alone (``inf``, written ``null``, without one).
* where a gap comes from: ``mean_steps`` and ``mean_outage_events`` of the flights against
  ``mean_optimal_steps`` and ``mean_optimal_outage_events`` of the oracle's routes (all over
  every episode with a finite optimum). A policy that takes fewer steps and more outage than
  the planner cuts through outage the optimum flies around.
* ``planner_on_given_map``: with a map error, the second baseline: the planner's route on
  the map the UAV is given, its actions replayed through the true dynamics and scored as a
  policy is (a dict of these same figures); None without a map error, where it is the
  oracle itself. :meth:`EvaluationSet.given_map_baseline` computes it either way.

Non-finite figures stay floats here; every JSON the project writes turns them into ``null``
(:mod:`uavoran.jsonio`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.lattice import actions_along
from uavoran.planner import Plan, Planner

if TYPE_CHECKING:
    from uavoran.env.map_observation import MapObserver
    from uavoran.radio.radiomap import RadioMap

Policy = Callable[[Any], Any]
"""Actions ``(n,)`` of observations: flat ones ``(n, obs_dim)``, or a map observation
(:class:`uavoran.env.map_observation.MapObservation`) where the policy has ``reads_map``."""


@dataclass
class EvaluationResult:
    """Scores of one evaluation (see the module docstring for each figure)."""

    success_rate: float
    optimality_gap: float
    mean_cost: float
    mean_optimal_cost: float
    mean_steps: float
    mean_outage_events: float
    mean_optimal_steps: float
    mean_optimal_outage_events: float
    gap_p10_p50_p90: list[float] | None
    optimality_gap_successful: float | None = None
    planner_on_given_map: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return dict(self.__dict__)


@dataclass
class Flown:
    """What flying the evaluation set did, per episode."""

    reached: np.ndarray
    steps: np.ndarray
    outage: np.ndarray
    final_xy_m: np.ndarray
    paths: list[np.ndarray]


class EvaluationSet:
    """``n`` fixed episodes of a scenario (or a pool of cities) with their oracle optima;
    ``given_maps`` in place of the scenario's maps as what the policies are given
    (:class:`~uavoran.env.core.TrajectoryCore`), the oracle's on the true maps either way.

    Attributes:
        core: the dynamics the policies fly (true outage; observations of the given map).
        oracles: per city, the planner on the true map (the optima, the failures' cost-to-go).
        optimal_cost, optimal_paths, optimal_steps, optimal_outage: the oracle's plan of each
            episode.
        has_map_error: whether the true maps differ from the given ones.
    """

    def __init__(
        self,
        env_config: EnvConfig,
        n: int = 200,
        seed: int = 12345,
        given_maps: list[RadioMap] | None = None,
    ):
        env_config = replace(env_config, exploring_start_fraction=0.0)
        self.env_config = env_config
        self.core = TrajectoryCore(env_config, n, given_maps)
        self.cost = env_config.cost
        self.has_map_error = self.core.has_map_error
        rng = np.random.default_rng(seed)
        self.cities, self.starts, self.targets = self.core.draw_episodes(rng, n)
        self.oracles = [
            Planner(rm, step_m=env_config.step_m, cost=self.cost) for rm in self.core.true_maps
        ]
        plans = self._plan(self.oracles)
        self.optimal_cost = np.array([p.cost for p in plans])
        self.optimal_paths = [p.path_xy_m for p in plans]
        self.optimal_steps = np.array([p.steps for p in plans])
        self.optimal_outage = np.array([p.outage_events for p in plans], dtype=np.float64)
        self._given_baseline: EvaluationResult | None = None
        self._map_observer: MapObserver | None = None  # built for the first that reads the map

    def _plan(self, planners: list[Planner]) -> list[Plan]:
        tolerance_m = self.env_config.reach_tolerance_m
        return [
            planners[c].plan(s, t, tolerance_m)
            for c, s, t in zip(self.cities, self.starts, self.targets, strict=True)
        ]

    def evaluate(self, policy: Policy, record_paths: bool = False) -> tuple[EvaluationResult, list]:
        """Fly every episode greedily with ``policy`` (batched over all episodes at once);
        with a map error the result carries the planner-on-the-given-map baseline."""
        flown = self._fly(policy, record_paths)
        result = self._score(flown)
        if self.has_map_error:
            result.planner_on_given_map = self.given_map_baseline().to_dict()
        return result, flown.paths

    def given_map_baseline(self) -> EvaluationResult:
        """The planner on the map the UAV is given: each episode's plan on the given map,
        its actions replayed through the true dynamics and scored as :meth:`evaluate` scores
        a policy. Computed once; without a map error it scores as the oracle (a zero gap)."""
        if self._given_baseline is None:
            if self.has_map_error:
                self._given_baseline = self.planner_on(self.core.given_maps)
            else:
                self._given_baseline = self._replayed(self.optimal_paths)
        return self._given_baseline

    def planner_on(self, maps: list[RadioMap]) -> EvaluationResult:
        """The planner on ``maps`` (one per city, on the cities' grids: a map given, a twin's
        fused map): each episode's plan on its city's map, its actions replayed through the
        true dynamics and scored as :meth:`evaluate` scores a policy."""
        planners = [Planner(rm, step_m=self.env_config.step_m, cost=self.cost) for rm in maps]
        return self._replayed([p.path_xy_m for p in self._plan(planners)])

    def _replayed(self, paths: list[np.ndarray]) -> EvaluationResult:
        routes = [actions_along(p, self.env_config.step_m) for p in paths]
        return self._score(self._fly(replay(routes), record_paths=False))

    def _fly(self, policy: Policy, record_paths: bool) -> Flown:
        core, n = self.core, len(self.starts)
        core.reset(np.random.default_rng(0), np.arange(n), self.starts, self.targets, self.cities)
        active = np.ones(n, dtype=bool)
        reached = np.zeros(n, dtype=bool)
        steps = np.zeros(n)
        outage = np.zeros(n)
        paths = [[p.copy()] for p in self.starts] if record_paths else []
        observe: Callable[[], Any] = core.observe
        if getattr(policy, "reads_map", False):
            if self._map_observer is None:
                from uavoran.env.map_observation import MapObserver

                self._map_observer = MapObserver(core)
            observe = self._map_observer.observe
        while active.any():
            actions = policy(observe())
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
        return Flown(reached, steps, outage, core.pos.copy(), [np.asarray(p) for p in paths])

    def _cost_to_go(self, failed: np.ndarray, final_xy_m: np.ndarray) -> np.ndarray:
        """The oracle's optimal cost from each failed episode's last position to its target."""
        tolerance_m = self.env_config.reach_tolerance_m
        return np.array(
            [
                self.oracles[self.cities[i]].plan(final_xy_m[i], self.targets[i], tolerance_m).cost
                for i in np.flatnonzero(failed)
            ]
        )

    def _score(self, flown: Flown) -> EvaluationResult:
        reached, steps, outage = flown.reached, flown.steps, flown.outage
        cost = self.cost.step_weight * steps + self.cost.outage_weight * outage
        finite = np.isfinite(self.optimal_cost)
        ok = reached & finite
        charged = cost.copy()
        failed = ~reached & finite
        if failed.any():
            charged[failed] += self._cost_to_go(failed, flown.final_xy_m)
        gaps = charged[finite] / self.optimal_cost[finite] - 1.0
        successful = cost[ok] / self.optimal_cost[ok] - 1.0
        return EvaluationResult(
            success_rate=float(reached.mean()),
            optimality_gap=float(gaps.mean()) if finite.any() else float("inf"),
            mean_cost=float(cost[ok].mean()) if ok.any() else float("inf"),
            mean_optimal_cost=float(self.optimal_cost[finite].mean()),
            mean_steps=float(steps[finite].mean()),
            mean_outage_events=float(outage[finite].mean()),
            mean_optimal_steps=float(self.optimal_steps[finite].mean()),
            mean_optimal_outage_events=float(self.optimal_outage[finite].mean()),
            gap_p10_p50_p90=np.percentile(gaps, [10, 50, 90]).tolist() if finite.any() else None,
            optimality_gap_successful=float(successful.mean()) if ok.any() else float("inf"),
        )


def replay(routes: list[np.ndarray]) -> Policy:
    """A policy that flies each episode's given actions (``routes[i]``, one per step) in
    order, then 0 once its route is flown (the episode has ended by then)."""
    step = [0]

    def policy(obs: np.ndarray) -> np.ndarray:
        t = step[0]
        step[0] += 1
        return np.array([r[t] if t < len(r) else 0 for r in routes], dtype=np.int64)

    return policy
