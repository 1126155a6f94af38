"""The trainer's ``on_progress`` callback (episode counts as they finish, and every
evaluation, the last one included), its time budget, and the model it keeps."""

import pytest

from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.trainer import TrainProgress, train
from uavoran.agent.transfer import default_config
from uavoran.model.checkpoint import SavedModel
from uavoran.model.policy import GreedyPolicy

pytestmark = pytest.mark.slow  # real trainings


def test_on_progress_reports_episodes_and_every_evaluation() -> None:
    config = default_config(
        "env2", max_episodes=12, num_envs=4, eval_episodes=10, eval_every_episodes=6
    )
    reports: list[TrainProgress] = []
    result = train(config, progress=False, on_progress=reports.append)
    episodes = [r.episodes for r in reports]
    assert episodes == sorted(episodes) and episodes[-1] == result.summary["episodes"]
    assert all(r.max_episodes == 12 for r in reports)
    evaluations = [r.latest for r in reports if r.latest is not None]
    assert evaluations and reports[-1].latest == result.evaluations[-1]
    assert {e.episode for e in evaluations} == {e.episode for e in result.evaluations}


def test_a_time_budget_stops_training_at_the_next_evaluation() -> None:
    config = default_config(
        "env2",
        max_episodes=10_000,
        max_time_s=1e-9,
        num_envs=4,
        eval_episodes=10,
        eval_every_episodes=6,
        stop_on_convergence=False,
    )
    result = train(config, progress=False)
    assert [e.episode >= 6 for e in result.evaluations] == [False, True]
    assert result.summary["episodes"] < 10_000


def test_keep_best_saves_the_best_evaluated_snapshot() -> None:
    config = default_config(
        "env2",
        max_episodes=24,
        num_envs=4,
        eval_episodes=10,
        eval_every_episodes=6,
        stop_on_convergence=False,
        keep_best=True,
        keep_best_success=0.5,
    )
    result = train(config, progress=False)

    def rank(e):  # success >= 50 % competes on its gap; below, success first
        ok = e.success_rate >= 0.5
        return (1, -e.optimality_gap, 0.0) if ok else (0, e.success_rate, -e.optimality_gap)

    best = max(result.evaluations, key=rank)
    assert len(result.evaluations) == 5
    assert result.summary["model_episode"] == best.episode
    assert result.summary["optimality_gap"] == best.optimality_gap
    # the saved weights are that snapshot's: flown again, they score what it scored
    model: SavedModel = result.model
    again, _ = EvaluationSet(config.env, 10, config.run.eval_seed).evaluate(GreedyPolicy(model))
    assert (again.success_rate, again.optimality_gap) == (best.success_rate, best.optimality_gap)
