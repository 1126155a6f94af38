"""The trainer's ``on_progress`` callback: episode counts as they finish, and every
evaluation, the last one included."""

from uavoran.agent.trainer import TrainProgress, train
from uavoran.agent.transfer import default_config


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
