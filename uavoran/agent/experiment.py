"""``uavoran experiment paper``: the paper's Table I, reproduced and compared.

For each seed: train ``base`` from scratch; then in every target scenario train from scratch
(the paper's "DDQN") and transfer from that seed's base model ("Transfer"). Report the Table I
metrics as mean and 95 % CI over seeds beside the paper's own figures.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from tqdm import tqdm

from uavoran.agent.config import TrainConfig
from uavoran.agent.trainer import TrainResult, train, write_outputs
from uavoran.agent.transfer import default_config, scenario_config, transfer_config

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
    "initial_optimality_gap",
    "episodes_to_gap_50pct",
    "episodes_to_gap_25pct",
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
    """A Table I metric of a run summary (``episodes_to_gap_50pct``: first episode within a 50 %
    gap, from the summary's ``episodes_to_gap``)."""
    if name.startswith("episodes_to_gap_"):
        gap = int(name.removeprefix("episodes_to_gap_").removesuffix("pct")) / 100
        return summary["episodes_to_gap"].get(f"{gap:g}")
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


def run_paper_experiment(
    seeds: int,
    out_dir: str | Path,
    quick: bool = False,
    targets: tuple[str, ...] = TARGETS,
    config: TrainConfig | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run every training, write per-run outputs, ``table.md``, ``table.csv`` and the plots."""
    from uavoran.plots import plot_energy_bars, plot_reward_bands

    out = Path(out_dir)
    base_cfg = config or default_config()
    if quick:
        base_cfg = quick_config(base_cfg)
    runs: dict[tuple[str, str], list[TrainResult]] = {}
    jobs = [
        (seed, scenario, kind)
        for seed in range(seeds)
        for scenario, kind in [("base", "scratch")]
        + [(t, k) for t in targets for k in ("scratch", "transfer")]
    ]
    bases: dict[int, TrainResult] = {}
    for seed, scenario, kind in tqdm(
        jobs, desc="experiment paper", unit="run", disable=not progress
    ):
        cfg = replace(scenario_config(base_cfg, scenario), seed=seed)
        if kind == "transfer":
            result = train(transfer_config(cfg), bases[seed].model, progress=False)
        else:
            result = train(cfg, progress=False)
        if scenario == "base":
            bases[seed] = result
        write_outputs(result, out / "runs" / f"{scenario}-{kind}-seed{seed}")
        runs.setdefault((scenario, kind), []).append(result)

    rows = []
    for (scenario, kind), results in runs.items():
        row: dict[str, Any] = {"scenario": scenario, "method": kind, "seeds": len(results)}
        for m in METRICS:
            mean, half, n = mean_ci([_metric(r.summary, m) for r in results])
            row[m], row[f"{m}_ci95"], row[f"{m}_n"] = mean, half, n
        row["converged_runs"] = sum(bool(r.summary["converged"]) for r in results)
        row["energy_method"] = results[0].summary["energy_method"]
        rows.append(row)
    write_table(rows, out, quick)
    curves = {
        f"{s} {k}": [np.array([e.ret for e in r.episodes]) for r in rs]
        for (s, k), rs in runs.items()
        if s != "base"
    }
    plot_reward_bands(curves, out / "reward_curves.png")
    plot_energy_bars(
        {
            s: {
                k: next(
                    (
                        r["energy_wh_per_km2"]
                        for r in rows
                        if r["scenario"] == s and r["method"] == k
                    ),
                    None,
                )
                for k in ("scratch", "transfer")
            }
            for s in targets
        },
        out / "energy.png",
        method=rows[0]["energy_method"],
    )
    summary = {
        "seeds": seeds,
        "quick": quick,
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


def write_table(rows: list[dict[str, Any]], out: Path, quick: bool) -> None:
    """``table.md`` (Table I layout, paper beside ours) and ``table.csv``."""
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
        "",
        "| metric | " + " | ".join(f"{s} scratch | {s} transfer" for s in scenarios) + " |",
        "|---" * (1 + 2 * len(scenarios)) + "|",
    ]
    spec = [
        ("optimality gap at episode 0 (zero-shot)", "initial_optimality_gap", 3),
        ("episodes to gap <= 50 %", "episodes_to_gap_50pct", 0),
        ("episodes to gap <= 25 %", "episodes_to_gap_25pct", 0),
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
