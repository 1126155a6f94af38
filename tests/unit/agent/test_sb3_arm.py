"""The study's Stable-Baselines3 DQN arm: the scratch arm's env and schedule, SB3's learner."""

import json

from uavoran.agent.evaluation import EvaluationSet
from uavoran.studies.sb3_arm import sb3_dqn_run
from uavoran.studies.study import _learner, run_settings


def test_the_sb3_arm_trains_on_the_studys_schedule_and_is_kept(tmp_path):
    run = {"seed": 0, **run_settings(8, quick=True), "eval_every_episodes": 4}
    config = _learner("scratch", "base", run, {"map_error_db": 6.0, "map_error_corr_m": 50.0})
    path = tmp_path / "base-sb3-dqn-seed0"
    sb3_dqn_run(path, config, EvaluationSet(config.env, 5, 777))
    summary = json.loads((path / "summary.json").read_text())
    assert [e["episode"] for e in summary["evaluations"]] == [0, 4, 8]
    assert summary["episodes"] == 8 and summary["env_steps"] >= 8
    cpu = [e["train_cpu_s"] for e in summary["evaluations"]]
    assert cpu[0] < cpu[1] < cpu[2] <= summary["train_cpu_s"]
    held_out = json.loads((path / "heldout.json").read_text())
    assert held_out["episodes"] == 5 and 0.0 <= held_out["success_rate"] <= 1.0
    assert held_out["planner_on_given_map"] is not None  # the map error reached the env
    first = (path / "summary.json").stat().st_mtime
    sb3_dqn_run(path, config, EvaluationSet(config.env, 5, 777))
    assert (path / "summary.json").stat().st_mtime == first
