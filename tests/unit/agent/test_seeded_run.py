"""A short seeded run in the foreground gives the same episodes and evaluations as it did
when these figures were recorded: a refactoring of the training loop must not change them.

The run is a child process with torch's portable kernels (``ATEN_CPU_CAPABILITY=default``)
and MKL's results made the same on every x86 CPU (``MKL_CBWR=COMPATIBLE``): with the kernels
each machine picks for itself, the same seed gives other floats on another CPU, and the
figures below would pin the machine rather than the code."""

import json
import os
import subprocess
import sys

import pytest

EVALUATIONS = [(0, 1.0, 0.707417), (16, 0.0, 1.249195), (32, 0.0, 1.150973), (40, 0.0, 1.11979)]
"""Episode, success and gap (failures charged their cost-to-go) of each evaluation."""
FIRST_RETURNS = [
    -968.55, -674.83, -886.63, -990.95, -1193.44, -1311.63,
    -1199.45, -1072.33, -765.03, -2199.67, -1083.78, -30.49,
]  # fmt: skip
GRADIENT_UPDATES = 1381
STEPS = 10062
PORTABLE_NUMERICS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}


def seeded_run() -> dict:
    """The pinned run's evaluations, first returns, updates and steps."""
    from uavoran.agent.evaluation import EvaluationSet
    from uavoran.agent.trainer import train
    from uavoran.agent.transfer import default_config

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
    eval_set = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
    result = train(config, progress=False, eval_set=eval_set, meter_kind="estimate")
    return {
        "evaluations": [
            (e.episode, e.success_rate, round(e.optimality_gap, 6)) for e in result.evaluations
        ],
        "returns": [round(e.ret, 2) for e in result.episodes[:12]],
        "updates": result.summary["gradient_updates"],
        "steps": sum(e.steps for e in result.episodes),
    }


@pytest.mark.slow
def test_a_seeded_foreground_run_is_reproduced_exactly() -> None:
    script = (
        "import json; from tests.unit.agent.test_seeded_run import seeded_run; "
        "print(json.dumps(seeded_run()))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, **PORTABLE_NUMERICS},
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(done.stdout.splitlines()[-1])
    assert [tuple(e) for e in got["evaluations"]] == EVALUATIONS
    assert got["returns"] == FIRST_RETURNS
    assert got["updates"] == GRADIENT_UPDATES
    assert got["steps"] == STEPS
