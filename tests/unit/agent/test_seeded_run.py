"""A short seeded run in the foreground gives the same episodes and evaluations as it did
when these figures were recorded: a refactoring of the training loop must not change them."""

import math

import pytest

from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.trainer import train
from uavoran.agent.transfer import default_config

EVALUATIONS = [(0, 1.0, 0.707417), (18, 0.0, math.inf), (32, 0.0, math.inf), (40, 0.0, math.inf)]
FIRST_RETURNS = [
    -674.83, -1011.99, -871.1, -1006.3, -1194.59, -1326.38,
    -1284.36, -1074.03, -1205.96, -1410.97, -38.63, -54.43,
]  # fmt: skip
GRADIENT_UPDATES = 1446
STEPS = 10369


@pytest.mark.slow
def test_a_seeded_foreground_run_is_reproduced_exactly():
    config = default_config(
        "env2",
        seed=3,
        max_episodes=40,
        num_envs=8,
        eval_episodes=10,
        eval_every_episodes=16,
        learning_starts=100,
        stop_on_convergence=False,
        eval_in_background=False,
    )
    eval_set = EvaluationSet(config.env, config.eval_episodes, config.eval_seed)
    result = train(config, progress=False, eval_set=eval_set, meter_kind="estimate")
    got = [(e.episode, e.success_rate, round(e.optimality_gap, 6)) for e in result.evaluations]
    assert got == EVALUATIONS
    assert [round(e.ret, 2) for e in result.episodes[:12]] == FIRST_RETURNS
    assert result.summary["gradient_updates"] == GRADIENT_UPDATES
    assert sum(e.steps for e in result.episodes) == STEPS
