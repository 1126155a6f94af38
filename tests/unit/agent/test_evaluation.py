import math
from dataclasses import replace

import numpy as np
import pytest

from uavoran.agent.config import training_env_config
from uavoran.agent.evaluation import EvaluationSet, replay
from uavoran.lattice import actions_along
from uavoran.planner import Planner


@pytest.fixture(scope="module")
def eval_set():
    return EvaluationSet(training_env_config("env2"), 12, seed=3)


def test_flying_the_planners_routes_scores_a_zero_gap_and_its_steps_and_outage(eval_set):
    routes = [actions_along(p, eval_set.env_config.step_m) for p in eval_set.optimal_paths]
    step = [0]

    def replay(obs: np.ndarray) -> np.ndarray:
        t = step[0]
        step[0] += 1
        return np.array([r[t] if t < len(r) else 0 for r in routes])

    result, _ = eval_set.evaluate(replay)
    assert result.success_rate == 1.0
    assert result.optimality_gap == pytest.approx(0.0, abs=1e-9)
    assert result.mean_steps == pytest.approx(result.mean_optimal_steps)
    assert result.mean_outage_events == pytest.approx(result.mean_optimal_outage_events)
    cost = eval_set.cost
    np.testing.assert_allclose(
        cost.step_weight * eval_set.optimal_steps + cost.outage_weight * eval_set.optimal_outage,
        eval_set.optimal_cost,
    )


def test_a_policy_that_flies_back_and_forth_fails_every_episode_at_s_max(eval_set):
    step = [0]

    def back_and_forth(obs: np.ndarray) -> np.ndarray:
        step[0] += 1
        return np.full(len(obs), step[0] % 2)  # forward, backward, forward, ...

    result, paths = eval_set.evaluate(back_and_forth, record_paths=True)
    assert result.success_rate == 0.0 and result.optimality_gap_successful == math.inf
    assert result.mean_steps == eval_set.core.max_steps
    # a failure is charged what it flew plus the oracle's cost-to-go from where it stopped
    cost, steps = eval_set.cost, eval_set.core.max_steps
    planner = Planner(eval_set.core.true_maps[0], eval_set.env_config.step_m, cost)
    tolerance_m = eval_set.env_config.reach_tolerance_m
    charged = [
        cost.step_weight * steps
        + cost.outage_weight * eval_set.core.outage_at(path[1:]).sum()
        + planner.plan(path[-1], target, tolerance_m).cost
        for path, target in zip(paths, eval_set.targets, strict=True)
    ]
    gaps = np.array(charged) / eval_set.optimal_cost - 1.0
    assert result.optimality_gap == pytest.approx(gaps.mean())
    assert result.gap_p10_p50_p90 == pytest.approx(np.percentile(gaps, [10, 50, 90]).tolist())
    assert result.optimality_gap > 1.0  # S_max steps to get nowhere


def test_the_successful_mean_and_the_charged_gap_agree_when_every_episode_succeeds(eval_set):
    routes = [actions_along(p, eval_set.env_config.step_m) for p in eval_set.optimal_paths]
    result, _ = eval_set.evaluate(replay(routes))
    assert result.optimality_gap_successful == pytest.approx(result.optimality_gap, abs=1e-12)
    assert result.planner_on_given_map is None  # no map error: the oracle is that baseline


def test_without_map_error_the_planner_on_the_given_map_is_the_oracle(eval_set):
    baseline = eval_set.given_map_baseline()
    assert baseline.success_rate == 1.0
    assert baseline.optimality_gap == pytest.approx(0.0, abs=1e-9)


@pytest.fixture(scope="module")
def erred_set():
    config = replace(training_env_config("env2"), map_error_db=10.0, map_error_corr_m=100.0)
    return EvaluationSet(config, 12, seed=3)


def test_with_map_error_the_oracle_plans_on_the_true_map_and_the_given_plan_does_worse(
    eval_set, erred_set
):
    # the same episodes, the optimum now on the true map
    np.testing.assert_array_equal(erred_set.starts, eval_set.starts)
    assert not np.allclose(erred_set.optimal_cost, eval_set.optimal_cost)
    baseline = erred_set.given_map_baseline()
    assert baseline.success_rate == 1.0  # the given plan's route is flyable: no-fly is known
    assert baseline.optimality_gap > 0.0
    # its cost is the given plan's route on the true map
    given = Planner(erred_set.core.given_maps[0], erred_set.env_config.step_m, erred_set.cost)
    tolerance_m = erred_set.env_config.reach_tolerance_m
    true_costs = []
    for s, t in zip(erred_set.starts, erred_set.targets, strict=True):
        path = given.plan(s, t, tolerance_m).path_xy_m
        outage = erred_set.core.true_maps[0].outage_at(path[1:]).astype(np.float64)
        true_costs.append(erred_set.cost.of(outage))
    gap = np.mean(np.array(true_costs) / erred_set.optimal_cost - 1.0)
    assert baseline.optimality_gap == pytest.approx(gap)
    # and an evaluation reports it next to the policy's own score
    result, _ = erred_set.evaluate(
        replay([actions_along(p, 10.0) for p in erred_set.optimal_paths])
    )
    assert result.optimality_gap == pytest.approx(0.0, abs=1e-9)
    assert result.planner_on_given_map == baseline.to_dict()
