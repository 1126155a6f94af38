"""The transfer study: its rows from loaded runs, its table, a quick study end to end (the
statistics themselves: test_survival.py)."""

import json

import pytest

from uavoran.studies.study import MILESTONES, study_rows, write_study_table


def _run(gaps: list[float], every: int = 100) -> dict:
    """A run summary of the study's shape: one evaluation per ``every`` episodes with these
    gaps (success 100 %), no early stop, its held-out score."""
    evaluations = [
        {
            "episode": every * i,
            "train_time_s": every * i / 100,
            "energy_wh": every * i / 1e4,
            "success_rate": 1.0,
            "optimality_gap": g,
        }
        for i, g in enumerate(gaps)
    ]
    last = evaluations[-1]
    return {
        "evaluations": evaluations,
        "episodes": last["episode"],
        "train_time_s": last["train_time_s"],
        "energy_wh": last["energy_wh"],
        "energy_method": "estimate: synthetic",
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
    assert by["base"]["gap25_episodes_reduction"][3] == "<="
    assert set(MILESTONES) == {"gap50", "gap25", "converged"}
    meta = {"seeds": 3, "quick": True, "speed_index": 500.0, "energy_method": "estimate"}
    write_study_table(rows, tmp_path, meta)
    table = (tmp_path / "table.md").read_text()
    header = next(line for line in table.splitlines() if line.startswith("| city | arm |"))
    assert "episodes to gap <= 25 %, KM median [95 % CI] (n reached / N)" in header

    def cells(arm: str) -> list[str]:
        row = next(line for line in table.splitlines() if line.startswith(f"| env2 | {arm} |"))
        return [c.strip() for c in row.strip("|").split("|")]

    # episodes to gap <= 25 %: a median past the budget is a bound, never n/a
    assert cells("base")[5].startswith(">= 1000 [") and cells("base")[5].endswith("(1/3)")
    assert cells("scratch")[5].startswith("500 [") and cells("scratch")[5].endswith("(2/3)")
    assert "n/a" not in cells("base")[4:9]


@pytest.mark.slow
def test_a_quick_study_runs_every_arm_and_resumes(tmp_path, capsys):
    from uavoran.cli import main

    out = tmp_path / "study"
    argv = ["experiment", "transfer", "--quick", "--seeds", "1", "--cities", "env2", "--jobs", "2"]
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
