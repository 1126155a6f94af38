"""The transfer study: its rows from loaded runs, its table, a quick study end to end (the
statistics themselves: test_survival.py, test_paired.py)."""

import json

import pytest

from uavoran.studies.study import MILESTONES, still_converged, study_rows, write_study_table


def _run(gaps: list[float], every: int = 100, cpu_per_episode: float = 0.01) -> dict:
    """A run summary of the study's shape: one evaluation per ``every`` episodes with these
    gaps (success 100 %), no early stop, its held-out score."""
    evaluations = [
        {
            "episode": every * i,
            "train_cpu_s": every * i * cpu_per_episode,
            "success_rate": 1.0,
            "optimality_gap": g,
        }
        for i, g in enumerate(gaps)
    ]
    last = evaluations[-1]
    return {
        "evaluations": evaluations,
        "episodes": last["episode"],
        "train_cpu_s": last["train_cpu_s"],
        "held_out": {"success_rate": 1.0, "optimality_gap": gaps[-1]},
    }


def test_study_rows_take_loaded_runs_and_the_table_says_what_a_cell_is(tmp_path):
    budget = 1000
    # scratch: 2 of 3 seeds get within 25 % (at 300 and 500); base: 1 of 3 (at 200)
    scratch = [_run([0.9, 0.6, 0.4, 0.2] + [0.2] * 7), _run([0.9] * 5 + [0.2] * 6)]
    scratch.append(_run([0.9] * 11))
    base = [_run([0.9, 0.6, 0.2] + [0.2] * 8), _run([0.9] * 11), _run([0.9] * 11)]
    runs = {("env2", "scratch"): scratch, ("env2", "base"): base}
    rows = study_rows(runs, budget)  # no files: the runs are passed in
    by = {r["arm"]: r for r in rows}
    assert by["scratch"]["gap25_episodes"] == 500 and by["scratch"]["gap25_runs"] == 2
    assert by["base"]["gap25_episodes"] is None and by["base"]["gap25_episodes_bound"] == budget
    assert set(MILESTONES) == {"gap50", "gap25", "gap15", "converged"}
    meta = {"seeds": 3, "quick": True, "speed_index": 500.0, "eval_every": 100}
    write_study_table(rows, tmp_path, meta)
    table = (tmp_path / "table.md").read_text()
    header = next(line for line in table.splitlines() if line.startswith("| city | arm |"))
    assert "episodes to gap <= 25 %, KM median [95 % CI] (n reached / N)" in header

    def cells(arm: str) -> list[str]:
        row = next(line for line in table.splitlines() if line.startswith(f"| env2 | {arm} |"))
        return [c.strip() for c in row.strip("|").split("|")]

    # episodes to gap <= 25 %: a median past the budget is a bound, never n/a
    assert cells("base")[4].startswith(">= 1000 [") and cells("base")[4].endswith("(1/3)")
    assert cells("scratch")[4].startswith("500 [") and cells("scratch")[4].endswith("(2/3)")


def test_an_arm_that_converges_where_scratch_never_does_is_paired_seed_by_seed():
    seeds = 10
    scratch = [_run([0.9] * 6, every=96) for _ in range(seeds)]  # never, censored at 480
    planning = [_run([0.2, 0.12, 0.08, 0.07, 0.06, 0.05], every=96) for _ in range(seeds)]
    rows = study_rows({("env1", "scratch"): scratch, ("env1", "planning"): planning}, 480)
    paired = rows[1]["paired_episodes"]
    assert (paired["reference_censored"], paired["arm_censored"]) == (seeds, 0)
    assert paired["median_difference"] == 192 - 480 and paired["ratio_kind"] == "<="
    assert paired["p_value"] == pytest.approx(2 / 2**seeds)
    # Holm over the table: two tests (episodes, CPU seconds), both at the smallest p
    assert paired["p_holm"] == pytest.approx(2 * 2 / 2**seeds)
    assert rows[1]["converged_episodes"] == 192 and rows[1]["converged_runs"] == seeds


def test_still_converged_counts_the_evaluations_after_the_first_converged_one():
    assert still_converged(_run([0.5, 0.08, 0.2, 0.09, 0.05])) == pytest.approx(2 / 3)
    assert still_converged(_run([0.5, 0.3])) is None


@pytest.mark.slow
def test_a_quick_study_runs_every_arm_and_resumes(tmp_path, capsys):
    from uavoran.cli import main

    out = tmp_path / "study"
    argv = ["experiment", "transfer", "--quick", "--seeds", "1", "--cities", "env2", "--jobs", "2"]
    arms = ("scratch", "base", "mlp-generalist", "planning", "planning-rl")
    arms += ("paper-scratch", "sb3-dqn")
    argv += ["--arms", ",".join(arms), "--out", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {r["arm"] for r in summary["rows"]} == set(arms)
    assert summary["map_error"] == {"map_error_db": 6.0, "map_error_corr_m": 50.0}
    assert summary["planner_on_given_map"]["env2"]["optimality_gap"] > 0
    for arm in arms:
        assert (out / "runs" / f"env2-{arm}-seed0" / "heldout.json").is_file()
    assert (out / "runs" / "base-scratch-seed0" / "model.safetensors").is_file()  # the parent
    table = (out / "table.md").read_text()
    assert "QUICK RUN" in table and "Kaplan-Meier" in table
    first = (out / "runs" / "env2-scratch-seed0" / "summary.json").stat().st_mtime
    assert main(argv) == 0  # resumes: nothing is trained again
    assert (out / "runs" / "env2-scratch-seed0" / "summary.json").stat().st_mtime == first
    capsys.readouterr()
    assert main([*argv, "--map-error-corr-m", "80"]) == 2  # not mixed with the runs it holds
    err = capsys.readouterr().err
    assert "map error 6 dB at 50 m; this study asks a budget of" in err
    assert "map error 6 dB at 80 m" in err  # what is not given stays the default
    assert main([*argv[:-3], "--arms", "mlp-generalist", "--out", str(out)]) == 2


def test_report_only_rebuilds_the_table_from_the_runs_summaries_alone(tmp_path, monkeypatch):
    """The committed summaries are enough: nothing trains, and a missing run is named."""
    from uavoran.errors import UserError
    from uavoran.studies import study

    monkeypatch.setattr(
        study, "given_map_baseline", lambda *a: {"success_rate": 1.0, "optimality_gap": 0.2}
    )
    kw = dict(cities=("env2",), arms=("scratch", "planning"), budget=480, report_only=True)
    with pytest.raises(UserError, match="no run env2-scratch-seed0"):
        study.run_transfer_study(2, tmp_path, **kw)
    for seed in range(2):
        for arm, gaps in (
            ("scratch", [0.9] * 6),
            ("planning", [0.2, 0.08, 0.06, 0.05, 0.05, 0.05]),
        ):
            path = tmp_path / "runs" / f"env2-{arm}-seed{seed}"
            path.mkdir(parents=True)
            run = _run(gaps, every=96)
            (path / "heldout.json").write_text(json.dumps(run.pop("held_out")))
            (path / "summary.json").write_text(json.dumps(run))
    summary = study.run_transfer_study(2, tmp_path, **kw)
    planning = next(r for r in summary["rows"] if r["arm"] == "planning")
    assert planning["converged_episodes"] == 96 and planning["paired_episodes"]["pairs"] == 2
    assert "## Paired against `scratch`" in (tmp_path / "table.md").read_text()


def test_a_finished_run_is_kept_from_its_summaries_alone(tmp_path):
    """A committed study holds each run's summaries, not its model: resuming it trains
    nothing again, not even a transferring arm's parent."""
    from uavoran.studies.experiment import run_dir
    from uavoran.studies.study import run_one

    path = run_dir(tmp_path, "env2", "base", 0)
    path.mkdir(parents=True)
    for name in ("summary.json", "heldout.json"):
        (path / name).write_text("{}")
    assert run_one(str(tmp_path), "env2", "base", 0, 16, True) == str(path)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [path.name]
