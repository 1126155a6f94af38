"""The transfer study's statistics: Kaplan-Meier medians with censoring, paired bootstrap."""

import json

import numpy as np
import pytest

from uavoran.agent.study import bootstrap_reduction, kaplan_meier, km_median


def test_kaplan_meier_by_hand():
    # 5 runs: events at 100, 200, 300; two censored at the budget 400
    times = np.array([300, 100, 400, 200, 400])
    observed = np.array([True, True, False, True, False])
    steps, survival = kaplan_meier(times, observed)
    np.testing.assert_allclose(steps, [100, 200, 300])
    np.testing.assert_allclose(survival, [4 / 5, 3 / 5, 2 / 5])
    assert km_median(times, observed) == 300


def test_censored_runs_count_they_are_not_dropped():
    # 2 of 5 converge early: dropping the censored ones would give a median of 150
    times = np.array([100, 200, 1000, 1000, 1000])
    observed = np.array([True, True, False, False, False])
    assert km_median(times, observed) is None
    # a censoring before the event time lowers the risk set, as Kaplan-Meier has it
    _, survival = kaplan_meier(np.array([50, 100, 200]), np.array([False, True, True]))
    np.testing.assert_allclose(survival, [0.5, 0.0])


def test_paired_bootstrap_reduction_and_its_bounds():
    rng = np.random.default_rng(0)
    scratch = (np.array([1000.0, 1200, 900, 1100, 1000, 950]), np.ones(6, bool))
    half = (scratch[0] / 2, np.ones(6, bool))
    point, low, high, kind = bootstrap_reduction(half, scratch, 3000, rng)
    assert kind == "=" and abs(point - 0.5) < 1e-9 and low <= 0.5 <= high
    same = bootstrap_reduction(scratch, scratch, 3000, rng)
    assert same[:3] == (0.0, 0.0, 0.0)
    never = (np.full(6, 3000.0), np.zeros(6, bool))
    assert bootstrap_reduction(half, never, 3000, rng)[3] == ">="
    assert bootstrap_reduction(never, scratch, 3000, rng)[3] == "<="
    assert bootstrap_reduction(never, never, 3000, rng)[0] is None


@pytest.mark.slow
def test_a_quick_study_runs_every_arm_and_resumes(tmp_path, capsys):
    from uavoran.cli import main

    out = tmp_path / "study"
    argv = ["experiment", "transfer", "--quick", "--seeds", "1", "--cities", "env2"]
    argv += ["--arms", "scratch,base,generalist,paper-scratch", "--out", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {r["arm"] for r in summary["rows"]} == {"scratch", "base", "generalist", "paper-scratch"}
    for arm in ("scratch", "base", "generalist", "paper-scratch"):
        assert (out / "runs" / f"env2-{arm}-seed0" / "heldout.json").is_file()
    assert (out / "runs" / "base-scratch-seed0" / "model.safetensors").is_file()  # the parent
    table = (out / "table.md").read_text()
    assert "QUICK RUN" in table and "Kaplan-Meier" in table
    first = (out / "runs" / "env2-scratch-seed0" / "summary.json").stat().st_mtime
    assert main(argv) == 0  # resumes: nothing is trained again
    assert (out / "runs" / "env2-scratch-seed0" / "summary.json").stat().st_mtime == first
    capsys.readouterr()
    assert main([*argv[:-3], "--arms", "generalist", "--out", str(out)]) == 2
