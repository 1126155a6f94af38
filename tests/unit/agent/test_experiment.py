"""``experiment paper``'s report from run outputs: a run that never converged is censored at its
budget, never dropped, so both arms of a cell cover the same seeds. (The experiment's training
runs end to end: test_training.py.)"""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from uavoran.agent.convergence import table_metrics
from uavoran.agent.record import Evaluation
from uavoran.studies.experiment import run_dir, write_report

BUDGET = 3000


def fake_run(path: Path, converges_at: int | None, every: int = 100) -> None:
    """The outputs of one run as the trainer writes them (``summary.json``, ``episodes.csv``):
    evaluated every ``every`` episodes, converged at ``converges_at`` (and stopped there), or
    never within :data:`BUDGET` (gap 30 % from episode 500 on)."""
    stop = converges_at or BUDGET
    evaluations = [
        Evaluation(
            episode=e,
            train_time_s=0.01 * e,
            energy_wh=1e-4 * e,
            success_rate=1.0,
            optimality_gap=0.05 if e == converges_at else (0.3 if e >= 500 else 0.8),
        )
        for e in range(0, stop + 1, every)
    ]
    summary = table_metrics(evaluations, np.ones(stop), 0.95, 0.10)
    summary |= {
        "energy_wh_per_km2": summary["energy_wh"] / 2.0,
        "area_km2": 2.0,
        "energy_method": "estimate: synthetic",
        "success_rate": 0.99,
        "optimality_gap": 0.09,
        "episodes": stop,
        "train_time_s": 0.01 * stop,
        "total_energy_wh": 1e-4 * stop,
        "straight_prior": True,
        "evaluations": [e.to_dict() for e in evaluations],
    }
    path.mkdir(parents=True, exist_ok=True)
    (path / "summary.json").write_text(json.dumps(summary))
    with open(path / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode", "return"])
        writer.writerows([i, -1.0] for i in range(stop))


PLAN = {
    ("base", "scratch"): [2000, 2500, 1500],
    # env1: one run from scratch never converges; the KM median is 1200, the mean of the two
    # that converged 1100
    ("env1", "scratch"): [1000, 1200, None],
    ("env1", "transfer"): [500, 700, 900],
    # env2: two of three from scratch never converge: its median lies past the budget
    ("env2", "scratch"): [1000, None, None],
    ("env2", "transfer"): [800, 900, None],
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    for (scenario, kind), converged in PLAN.items():
        for seed, at in enumerate(converged):
            fake_run(run_dir(out, scenario, kind, seed), at)
    summary = write_report(out, 3, ("env1", "env2"), quick=False, budget=BUDGET)
    return out, summary


def _cells(table: str, label: str) -> list[str]:
    row = next(line for line in table.splitlines() if line.startswith(f"| {label}"))
    return [c.strip() for c in row.strip("|").split("|")][1:]


def test_a_censored_run_makes_a_bound_not_a_mean_over_the_converged(report):
    out, _ = report
    table = (out / "table.md").read_text()
    env1_scratch, env1_transfer, env2_scratch, env2_transfer = _cells(
        table, "episodes to convergence (gap <= 10 %), KM median [95 % CI]"
    )
    assert env1_scratch.startswith("1200 [") and env1_scratch.endswith("(2/3)")
    assert env1_transfer.startswith("700 [") and env1_transfer.endswith("(3/3)")
    assert env2_scratch.startswith(">= 3000 [") and env2_scratch.endswith("(1/3)")
    assert env2_transfer.startswith("900 [") and env2_transfer.endswith("(2/3)")
    # the means over the runs that converged would read 1100, 1000 (1/3) and 850
    assert _cells(table, "runs converged") == ["2/3", "3/3", "1/3", "2/3"]
    time = _cells(table, "training time to convergence (s)")
    energy = _cells(table, "energy to convergence (Wh)")
    assert time[2].startswith(">= 30.0 [") and energy[2].startswith(">= 0.3000 [")
    assert time[0].startswith("12.0 [") and energy[0].startswith("0.1200 [")
    assert "Energy: estimate: synthetic." in table
    assert "1950" in table  # the paper's Table I beside


def test_the_reductions_are_paired_and_bounded_where_a_median_is_censored(report):
    out, summary = report
    table = (out / "table.md").read_text()
    by = {(r["scenario"], r["method"]): r for r in summary["rows"]}
    # env1: 1 - 700 / 1200; env2: scratch's median lies past the budget, so >= 1 - 900 / 3000
    point, low, high, kind = by[("env1", "transfer")]["convergence_episode_reduction"]
    assert kind == "=" and point == pytest.approx(1 - 700 / 1200) and low <= point <= high
    point, _, _, kind = by[("env2", "transfer")]["convergence_episode_reduction"]
    assert kind == ">=" and point == pytest.approx(1 - 900 / 3000)
    reductions = {c[0]: c[1:] for c in (_row(table, s) for s in ("env1", "env2"))}
    assert reductions["env1"][1].startswith("41.7 % [")
    assert reductions["env2"][1].startswith(">= 70.0 % [")
    assert "| paper: env1 |  | 46.2 % | 56.0 % | 30.8 % | 69.0 % |" in table
    scratch = by[("env2", "scratch")]
    assert scratch["convergence_episode"] is None and scratch["convergence_episode_bound"] == 3000
    assert scratch["convergence_episode_reached"] == 1 and scratch["converged_runs"] == 1
    assert by[("base", "scratch")]["convergence_episode"] == 2000
    # the JSON report and the CSV hold the same rows
    saved = json.loads((out / "summary.json").read_text())["rows"][3]
    assert (saved["scenario"], saved["method"]) == ("env2", "scratch")
    assert saved["convergence_episode"] is None
    rows = list(csv.DictReader((out / "table.csv").read_text().splitlines()))
    assert json.loads(rows[3]["convergence_episode_ci95"])[1] is None
    assert rows[3]["convergence_episode_bound"] == "3000.0"


def _row(table: str, scenario: str) -> list[str]:
    row = next(line for line in table.splitlines() if line.startswith(f"| {scenario} |"))
    return [c.strip() for c in row.strip("|").split("|")]


def test_a_kept_run_of_another_map_error_is_refused(tmp_path):
    from dataclasses import replace

    from tests.support.models import untrained_base
    from uavoran.agent.config import TrainConfig
    from uavoran.errors import UserError
    from uavoran.model.checkpoint import save_model
    from uavoran.studies.experiment import train_or_keep

    kept = untrained_base()
    save_model(tmp_path / "model.safetensors", kept)
    (tmp_path / "summary.json").write_text("{}")
    config = TrainConfig.from_dict(kept.config)
    assert train_or_keep(tmp_path, config, None).model_id == kept.model_id  # the same world
    erred = replace(config, env=replace(config.env, map_error_db=6.0))
    with pytest.raises(UserError, match=r"flew the map error .* this study flies"):
        train_or_keep(tmp_path, erred, None)
