"""``uavoran experiment paper``: the paper's Table I, reproduced and compared.

For each seed: train ``base`` from scratch; then in every target scenario train from scratch
(the paper's "DDQN") and transfer from that seed's base model ("Transfer"). Report the Table I
metrics as mean and 95 % CI over seeds beside the paper's own figures. Every run writes its own
outputs, the report is built from them, and runs already written are kept: an interrupted
experiment resumes where it stopped.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from tqdm import tqdm

from uavoran.agent.checkpoint import SavedModel, load_model
from uavoran.agent.config import TrainConfig
from uavoran.agent.convergence import Evaluation, first_within
from uavoran.agent.trainer import train, write_outputs
from uavoran.agent.transfer import default_config, scenario_config
from uavoran.errors import UserError

TARGETS = ("env1", "env2", "munich", "etoile")

PAPER_TABLE_I: dict[str, dict[str, dict[str, float]]] = {
    "env1": {
        "scratch": {
            "convergence_episode": 1950,
            "convergence_time_h": 2.43,
            "episodes_to_95_success": 2100,
            "energy_wh": 2.34,
        },
        "transfer": {
            "convergence_episode": 1050,
            "convergence_time_h": 1.07,
            "episodes_to_95_success": 650,
            "energy_wh": 1.62,
        },
    },
    "env2": {
        "scratch": {
            "convergence_episode": 2430,
            "convergence_time_h": 3.05,
            "episodes_to_95_success": 2300,
            "energy_wh": 2.15,
        },
        "transfer": {
            "convergence_episode": 1350,
            "convergence_time_h": 1.63,
            "episodes_to_95_success": 750,
            "energy_wh": 0.89,
        },
    },
}
"""The paper's Table I (simulated ENV1/ENV2; RTX 3070 Ti laptop GPU + i9-12900H, pyJoules).
Its ray-traced cities (Wireless InSite, Ottawa and Rosslyn) have no table: in the text, Ottawa
converges at ~1750 (DDQN) vs ~1000 (TL) episodes with 47.39 % less energy, Rosslyn at 1648
vs 1106 with 36.97 % less."""

METRICS = (
    "initial_success_rate",
    "initial_optimality_gap",
    "episodes_to_gap_50pct",
    "episodes_to_gap_25pct",
    "episodes_to_gap_15pct",
    "convergence_episode",
    "convergence_time_s",
    "episodes_to_95_success",
    "energy_wh",
    "energy_wh_per_km2",
    "success_rate",
    "optimality_gap",
)


def quick_config(config: TrainConfig) -> TrainConfig:
    """The CI-sized variant: tiny budgets, small evaluation set (not for reported figures)."""
    return replace(
        config,
        max_episodes=16,
        eval_every_episodes=16,
        eval_episodes=20,
        num_envs=16,
        learning_starts=500,
        buffer_size=20_000,
    )


def _metric(summary: dict[str, Any], name: str) -> float | None:
    """A Table I metric of a run summary (``episodes_to_gap_50pct``: the first evaluation of the
    summary's ``evaluations`` within a 50 % gap, by :func:`first_within`)."""
    if name.startswith("episodes_to_gap_"):
        gap = int(name.removeprefix("episodes_to_gap_").removesuffix("pct")) / 100
        evaluations = [Evaluation(**e) for e in summary["evaluations"]]
        success = summary.get("success_threshold", TrainConfig.success_threshold)
        first = first_within(evaluations, success, gap)
        return first.episode if first else None
    return summary.get(name)


def mean_ci(values: list[float | None]) -> tuple[float | None, float | None, int]:
    """Mean, 95 % CI half-width (Student t) and count of the non-missing values."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return None, None, 0
    if len(v) == 1:
        return float(v[0]), None, 1
    half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
    return float(v.mean()), float(half), len(v)


def run_dir(out: Path, scenario: str, kind: str, seed: int) -> Path:
    """Where one run of the experiment writes its outputs."""
    return out / "runs" / f"{scenario}-{kind}-seed{seed}"


def train_or_keep(path: Path, config: TrainConfig, parent: SavedModel | None) -> SavedModel:
    """Train into ``path``, or keep the run already there (a resumed experiment)."""
    if (path / "summary.json").is_file() and (path / "model.safetensors").is_file():
        return load_model(path / "model.safetensors")
    result = train(config, parent, progress=False)
    write_outputs(result, path)
    return result.model


def run_seed(seed: int, out_dir: str, config: dict[str, Any], targets: tuple[str, ...]) -> int:
    """Every run of one seed: ``base`` from scratch, then each target from scratch and by
    transfer from that base. Outputs go to :func:`run_dir`; runs already there are kept. Takes
    and returns plain values, so it can run in a worker process."""
    out, base_cfg = Path(out_dir), TrainConfig.from_dict(config)
    cfg = replace(scenario_config(base_cfg, "base"), seed=seed)
    base = train_or_keep(run_dir(out, "base", "scratch", seed), cfg, None)
    for scenario in targets:
        cfg = replace(scenario_config(base_cfg, scenario), seed=seed)
        train_or_keep(run_dir(out, scenario, "scratch", seed), cfg, None)
        train_or_keep(run_dir(out, scenario, "transfer", seed), cfg, base)
    return seed


def _learner(summary: dict[str, Any]) -> bool:
    """Whether a run's summary says it learned with the straight-flight prior (summaries from
    before the key existed did)."""
    return summary.get("straight_prior", True)


def check_same_learner(out: Path, config: TrainConfig) -> None:
    """Refuse to resume an experiment whose runs in ``out`` learned with the other learner
    (with or without the prior): one table must not mix them."""
    wanted = config.uses_prior
    for path in sorted(out.glob("runs/*/summary.json")):
        if _learner(json.loads(path.read_text())) != wanted:
            raise UserError(
                f"{path.parent} was trained {'without' if wanted else 'with'} the straight-flight "
                f"prior, this experiment trains {'with' if wanted else 'without'} it: use another "
                "--out (or the same --no-prior setting) so that one table holds one learner"
            )


def run_paper_experiment(
    seeds: int,
    out_dir: str | Path,
    quick: bool = False,
    targets: tuple[str, ...] = TARGETS,
    config: TrainConfig | None = None,
    progress: bool = True,
    jobs: int = 1,
) -> dict[str, Any]:
    """Run every training (``jobs`` seeds at a time, each in its own process with one torch
    thread when ``jobs > 1``), then write ``table.md``, ``table.csv`` and the plots from the
    runs' outputs. Runs already in ``out_dir`` are kept, so an interrupted experiment resumes."""
    out = Path(out_dir)
    base_cfg = config or default_config()
    if quick:
        base_cfg = quick_config(base_cfg)
    check_same_learner(out, base_cfg)
    if jobs > 1:
        base_cfg = replace(base_cfg, torch_threads=1)
    args = [(seed, str(out), base_cfg.to_dict(), tuple(targets)) for seed in range(seeds)]
    bar = tqdm(total=seeds, desc="experiment paper", unit="seed", disable=not progress)
    if jobs > 1:
        with multiprocessing.get_context("spawn").Pool(min(jobs, seeds)) as pool:
            for _ in pool.imap_unordered(_run_seed_args, args):
                bar.update()
    else:
        for a in args:
            run_seed(*a)
            bar.update()
    bar.close()
    return write_report(out, seeds, targets, quick)


def _run_seed_args(args: tuple[int, str, dict[str, Any], tuple[str, ...]]) -> int:
    return run_seed(*args)


def write_report(out: Path, seeds: int, targets: tuple[str, ...], quick: bool) -> dict[str, Any]:
    """Table I and the plots from the runs' ``summary.json`` and ``episodes.csv``."""
    from uavoran.plots import plot_energy_bars, plot_reward_bands

    keys = [("base", "scratch")] + [(t, k) for t in targets for k in ("scratch", "transfer")]
    summaries: dict[tuple[str, str], list[dict[str, Any]]] = {}
    returns: dict[tuple[str, str], list[np.ndarray]] = {}
    for scenario, kind in keys:
        for seed in range(seeds):
            path = run_dir(out, scenario, kind, seed)
            summaries.setdefault((scenario, kind), []).append(
                json.loads((path / "summary.json").read_text())
            )
            with open(path / "episodes.csv", newline="") as f:
                rets = [float(row["return"]) for row in csv.DictReader(f)]
            returns.setdefault((scenario, kind), []).append(np.array(rets))
    rows = []
    for (scenario, kind), runs in summaries.items():
        row: dict[str, Any] = {"scenario": scenario, "method": kind, "seeds": len(runs)}
        for m in METRICS:
            mean, half, n = mean_ci([_metric(r, m) for r in runs])
            row[m], row[f"{m}_ci95"], row[f"{m}_n"] = mean, half, n
        row["converged_runs"] = sum(bool(r["converged"]) for r in runs)
        row["energy_method"] = runs[0]["energy_method"]
        rows.append(row)
    prior = _learner(summaries[("base", "scratch")][0])
    write_table(rows, out, quick, prior)
    plot_reward_bands(
        {f"{s} {k}": r for (s, k), r in returns.items() if s != "base"}, out / "reward_curves.png"
    )
    by = {(r["scenario"], r["method"]): r for r in rows}
    plot_energy_bars(
        {s: {k: by[(s, k)]["energy_wh_per_km2"] for k in ("scratch", "transfer")} for s in targets},
        out / "energy.png",
        method=rows[0]["energy_method"],
    )
    summary = {
        "seeds": seeds,
        "quick": quick,
        "straight_prior": prior,
        "rows": rows,
        "files": {
            n: str(out / n) for n in ("table.md", "table.csv", "reward_curves.png", "energy.png")
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def _fmt(mean: float | None, half: float | None, n: int, seeds: int, digits: int = 1) -> str:
    """``mean ± half``, with ``(n/seeds runs)`` when some runs never got there."""
    if mean is None:
        return "n/a"
    text = f"{mean:.{digits}f}" + (f" ± {half:.{digits}f}" if half is not None else "")
    return text + (f" ({n}/{seeds} runs)" if n < seeds else "")


def write_table(
    rows: list[dict[str, Any]], out: Path, quick: bool, straight_prior: bool = True
) -> None:
    """``table.md`` (Table I layout, paper beside ours) and ``table.csv``; ``straight_prior``
    says which learner the runs used (``experiment paper --no-prior``: without)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    by = {(r["scenario"], r["method"]): r for r in rows}
    scenarios = [s for s in dict.fromkeys(r["scenario"] for r in rows) if s != "base"]
    lines = [
        "# Table I: Dueling DDQN with multi-step returns (from scratch) vs transfer learning",
        "",
        "Ours: mean ± 95 % CI over seeds, over the runs that got there when some did not"
        " ((k/n runs); n/a = none did). Paper: its Table I.",
        f"Energy: {rows[0]['energy_method']}."
        + (" QUICK RUN: not for reporting." if quick else ""),
        "Learner: "
        + (
            "the Q-network corrects the exact straight-flight prior (every run, scratch included,"
            " starts from a policy that flies straight to its target)."
            if straight_prior
            else "no prior (--no-prior): the Q-network starts from nothing, as the paper's does."
        ),
        "",
        "| metric | " + " | ".join(f"{s} scratch | {s} transfer" for s in scenarios) + " |",
        "|---" * (1 + 2 * len(scenarios)) + "|",
    ]
    spec = [
        ("greedy success at episode 0 (zero-shot)", "initial_success_rate", 3),
        ("optimality gap at episode 0, reached episodes", "initial_optimality_gap", 3),
        ("episodes to gap <= 50 %", "episodes_to_gap_50pct", 0),
        ("episodes to gap <= 25 %", "episodes_to_gap_25pct", 0),
        ("episodes to gap <= 15 %", "episodes_to_gap_15pct", 0),
        ("convergence episodes (gap <= 10 %)", "convergence_episode", 0),
        ("convergence time (s)", "convergence_time_s", 1),
        ("episodes to 95 % success", "episodes_to_95_success", 0),
        ("energy (Wh)", "energy_wh", 4),
        ("energy per 1000 x 1000 m (Wh)", "energy_wh_per_km2", 4),
        ("final greedy success", "success_rate", 3),
        ("final optimality gap", "optimality_gap", 3),
    ]
    for label, key, digits in spec:
        cells = []
        for s in scenarios:
            for k in ("scratch", "transfer"):
                r = by.get((s, k))
                if r is None:
                    cells.append("")
                    continue
                cells.append(_fmt(r[key], r[f"{key}_ci95"], r[f"{key}_n"], r["seeds"], digits))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Paper (RTX 3070 Ti laptop GPU): ",
        "",
        "| metric | " + " | ".join(f"{s} DDQN | {s} Transfer" for s in PAPER_TABLE_I) + " |",
        "|---" * (1 + 2 * len(PAPER_TABLE_I)) + "|",
    ]
    for key in ("convergence_episode", "convergence_time_h", "episodes_to_95_success", "energy_wh"):
        cells = [
            str(PAPER_TABLE_I[s][k][key]) for s in PAPER_TABLE_I for k in ("scratch", "transfer")
        ]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
