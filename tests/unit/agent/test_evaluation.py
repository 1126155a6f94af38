import numpy as np
import pytest

from uavoran.agent.config import training_env_config
from uavoran.agent.evaluation import EvaluationSet
from uavoran.lattice import actions_along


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

    result, _ = eval_set.evaluate(back_and_forth)
    assert result.success_rate == 0.0 and result.optimality_gap == float("inf")
    assert result.mean_steps == eval_set.core.max_steps
