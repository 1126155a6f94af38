"""Evaluations in a child process: the same scores as in the training process, failures that
surface, a background run that keeps its converged snapshot while it trained on, and the fall
back to evaluating in the training process when the child dies."""

import json
import subprocess
import sys

import pytest
import torch

from uavoran.agent.config import model_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.evaluation_process import EvaluationProcess
from uavoran.agent.trainer import train
from uavoran.agent.transfer import default_config
from uavoran.model.network import build_network

pytestmark = pytest.mark.slow  # each test spawns an evaluation process or trains


def small_config(**overrides):
    """A run of a few seconds in ``env2``."""
    fields = dict(max_episodes=24, num_envs=4, eval_episodes=10, eval_every_episodes=8)
    return default_config("env2", **(fields | overrides))


def test_the_child_scores_a_snapshot_as_the_training_process_does() -> None:
    config = small_config()
    eval_set = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
    spec = model_spec(config, eval_set.core.obs_dim, 4)
    network = build_network(spec)
    torch.manual_seed(1)
    with torch.no_grad():  # not the prior alone: heads with random weights
        network.advantage.weight.normal_(0.0, 0.1)
    here, _ = eval_set.evaluate(lambda o: network(torch.as_tensor(o)).argmax(1).numpy())
    with EvaluationProcess(config) as child:
        child.submit(network.state_dict(), spec)
        child.submit(network.state_dict(), spec)
        first, second = child.result(), child.result()
        assert child.pending == 0 and not child.ready()
    assert first == here == second


def test_a_failure_in_the_child_is_raised_with_its_traceback() -> None:
    config = small_config()
    with EvaluationProcess(config) as child:
        child.submit({"no.such.weight": torch.zeros(1)}, model_spec(config, 250, 4))
        with pytest.raises(RuntimeError, match=r"(?s)evaluation process failed.*Missing key"):
            child.result()
        with pytest.raises(RuntimeError, match="no evaluation is pending"):
            child.result()


def test_background_and_foreground_runs_record_the_same_evaluations() -> None:
    background = train(small_config(stop_on_convergence=False), progress=False)
    foreground = train(
        small_config(stop_on_convergence=False, eval_in_background=False), progress=False
    )
    scores = [
        [(e.episode, e.success_rate, e.optimality_gap) for e in r.evaluations]
        for r in (background, foreground)
    ]
    assert len(scores[0]) == 4 and scores[0] == scores[1]
    for key in ("success_rate", "optimality_gap", "episodes", "gradient_updates"):
        assert background.summary[key] == foreground.summary[key]


def test_a_background_run_keeps_the_converged_snapshot_it_trained_past() -> None:
    # the untrained network (the straight-flight prior) passes these thresholds at episode 0;
    # the run learns on from the first step while the child starts up and scores it
    config = small_config(
        max_episodes=10_000, success_threshold=0.0, gap_threshold=100.0, learning_starts=8
    )
    result = train(config, progress=False)
    assert result.summary["gradient_updates"] > 0  # it did train past the snapshot
    assert [e.episode for e in result.evaluations] == [0]
    assert result.summary["convergence_episode"] == 0
    state = result.model.state_dict
    assert not state["value.weight"].any() and not state["advantage.weight"].any()
    torch.manual_seed(config.run.seed)  # as the trainer seeds before it builds the network
    untrained = build_network(model_spec(config, result.model.obs_dim, 4))
    assert torch.equal(state["trunk.0.weight"], untrained.state_dict()["trunk.0.weight"])


def test_a_script_without_a_main_guard_falls_back_to_evaluating_in_process(tmp_path) -> None:
    # a spawned child re-runs such a script and dies trying to start its own child: the run
    # must go on, evaluating in the training process, and score the same
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import json\n"
        "from uavoran.agent.trainer import train\n"
        "from uavoran.agent.transfer import default_config\n"
        "config = default_config('env2', max_episodes=16, num_envs=4, eval_episodes=10,\n"
        "                        eval_every_episodes=8, stop_on_convergence=False)\n"
        "result = train(config, progress=False)\n"
        "print(json.dumps([[e.episode, e.optimality_gap] for e in result.evaluations]))\n"
    )
    run = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=False
    )
    assert run.returncode == 0, run.stderr
    assert "evaluating in the training process" in run.stderr
    scores = json.loads(run.stdout.strip().splitlines()[-1])
    foreground = train(
        small_config(max_episodes=16, stop_on_convergence=False, eval_in_background=False),
        progress=False,
    )
    assert scores == [[e.episode, e.optimality_gap] for e in foreground.evaluations]
