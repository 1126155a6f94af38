"""Distillation runs: a model of the planning format, validations on the validation cities
only, and a run that resumes where its state file left it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from uavoran.agent.pretrain import (
    MODEL_FILE,
    STATE_FILE,
    SUMMARY_FILE,
    TEST_CITIES,
    VALIDATION_CITIES,
    PretrainConfig,
    run,
)
from uavoran.errors import UserError
from uavoran.model.checkpoint import PLANNING_FORMAT, header_metadata, load_model
from uavoran.model.policy import policy_of

TINY = PretrainConfig(
    cities=1,
    updates=2,
    maps_per_update=2,
    states_per_map=16,
    fly_every=2,
    validate_every=2,
    validation=("gen-1000",),
    validation_episodes=3,
)


def test_validation_never_touches_a_test_city() -> None:
    assert not set(VALIDATION_CITIES) & set(TEST_CITIES)


def test_a_run_writes_a_planning_model_and_resumes(tmp_path: Path) -> None:
    summary = run(TINY, tmp_path, progress=False)
    assert summary["updates"] == 2 and [v["updates"] for v in summary["validations"]] == [2]
    assert summary["best_updates"] == 2
    assert header_metadata((tmp_path / MODEL_FILE).read_bytes())["format"] == PLANNING_FORMAT
    model = load_model(tmp_path / MODEL_FILE)
    assert model.plans and model.scenario == "generated-1"
    assert policy_of(model).reads_map
    # extended: it resumes at update 2 and validates again at 4
    longer = run(replace(TINY, updates=4), tmp_path, progress=False)
    assert [v["updates"] for v in longer["validations"]] == [2, 4]
    assert longer["cpu_s"] > summary["cpu_s"]
    assert json.loads((tmp_path / SUMMARY_FILE).read_text())["updates"] == 4
    assert (tmp_path / STATE_FILE).exists()


def test_a_state_of_other_settings_is_refused(tmp_path: Path) -> None:
    run(TINY, tmp_path, progress=False)
    with pytest.raises(UserError, match="other settings \\(lr\\)"):
        run(replace(TINY, lr=1e-4), tmp_path, progress=False)


def test_the_cli_evaluates_a_planning_model_and_checks_its_options(tmp_path, capsys) -> None:
    from services.cli import main

    run(TINY, tmp_path, progress=False)
    argv = ["evaluate", str(tmp_path / MODEL_FILE), "--scenario", "base", "--episodes", "4"]
    assert main([*argv, "--seed", "7", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["held_out"] and 0.0 <= report["success_rate"] <= 1.0
    assert report["optimality_gap"] >= 0.0
    out = ["pretrain", "--out", str(tmp_path / "other"), "--max-episodes", "5"]
    assert main(out) == 2
    assert "budgets of --learner mlp-rl" in capsys.readouterr().err


def test_transfer_from_a_planning_model_fine_tunes_it(tmp_path, capsys) -> None:
    from services.cli import main

    run(TINY, tmp_path / "pre", progress=False)
    model = str(tmp_path / "pre" / MODEL_FILE)
    argv = ["transfer", "--from", model, "--scenario", "base", "--map-error-db", "6"]
    out = ["--out", str(tmp_path / "ft")]
    assert main([*argv, *out, "--max-episodes", "8", "--eval-every-episodes", "8", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 8 and [e["episode"] for e in summary["evaluations"]] == [0, 8]
    assert summary["map_error"]["db"] == 6.0
    assert {"convergence_episode", "convergence_cpu_s", "lowest_success_rate"} <= set(summary)
    assert summary["planner_on_given_map"]["optimality_gap"] >= 0.0
    assert json.loads((tmp_path / "ft" / "summary.json").read_text())["episodes"] == 8
    tuned = load_model(tmp_path / "ft" / "model.safetensors")  # the model it wrote flies
    assert tuned.model_id == summary["model_id"] and tuned.parent == summary["parent"]
    assert tuned.plans and tuned.scenario == "base" and tuned.residuals
    evaluate = ["evaluate", str(tmp_path / "ft" / "model.safetensors"), "--episodes", "3"]
    assert main([*evaluate, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)  # its own city's map error, its own set
    assert report["map_error"]["db"] == 6.0 and not report["held_out"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--lr", "0.1"]) == 2
    assert "not --lr" in capsys.readouterr().err
    assert main([*argv, "--out", str(tmp_path / "b"), "--max-episodes", "10"]) == 2
    assert "multiples of 8" in capsys.readouterr().err


def test_one_step_returns_on_the_exact_values_are_the_exact_q() -> None:
    """The RL-only labels are Bellman backups: on the optimal values they give the teacher's
    Q back, at every free node that is not a goal."""
    import numpy as np
    import torch

    from uavoran.agent.pretrain import City, draw_episode, td_labels

    city = City("gen-3")
    teacher = draw_episode(city, np.random.default_rng(5), TINY)
    assert not draw_episode(city, np.random.default_rng(5), replace(TINY, labels="td")).q.any()
    rl = replace(teacher, q=np.zeros_like(teacher.q))
    td_labels(rl, torch.from_numpy(teacher.q.max(axis=0)), TINY)
    where = teacher.reachable
    assert np.allclose(rl.q[:, where], teacher.q[:, where], atol=1e-4)


def test_unknown_labels_are_refused() -> None:
    with pytest.raises(UserError, match="labels must be"):
        PretrainConfig(labels="oracle")
