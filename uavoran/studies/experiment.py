"""``uavoran experiment paper``: the paper's Table I, reproduced and compared.

For each seed: train ``base`` from scratch; then in every target scenario train from scratch
(the paper's "DDQN") and transfer from that seed's base model ("Transfer"), each run stopping
at convergence or at its budget. Runs are paired by seed. The report, per scenario and arm:
the runs that converged (n/N); episodes, training time and energy to convergence (and to the
looser gaps, and to 95 % training success) as Kaplan-Meier medians with 95 % bootstrap CIs, a
run that never got there censored where it stopped, never dropped (``>= X`` where fewer than
half got there); the zero-shot and final scores as medians with 95 % bootstrap CIs; and for
transfer the reduction against scratch, ``1 - transfer / scratch``, with a 95 % paired
bootstrap CI (:mod:`uavoran.studies.survival`, as ``experiment transfer`` reports). The paper's
own figures stand beside. Every run is a task (:mod:`uavoran.studies.runner`: on Ray, one CPU
each) that writes its own outputs, the report is built from them, and runs already written are
kept: an interrupted experiment resumes where it stopped.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.agent.config import RunConfig, TrainConfig
from uavoran.agent.trainer import train, write_outputs
from uavoran.agent.transfer import default_config, scenario_config
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel, load_model
from uavoran.studies.runner import RayRunner, Run, Runner, run_all
from uavoran.studies.survival import (
    bootstrap_reduction,
    format_ci,
    format_km,
    km_median_ci,
    median_ci,
    milestone_events,
)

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


def _paper_cut(scenario: str, key: str) -> float:
    table = PAPER_TABLE_I[scenario]
    return 1.0 - table["transfer"][key] / table["scratch"][key]


PAPER_REDUCTIONS: dict[str, dict[str, float]] = {
    **{
        s: {
            "episodes": _paper_cut(s, "convergence_episode"),
            "time": _paper_cut(s, "convergence_time_h"),
            "energy": _paper_cut(s, "energy_wh"),
            "episodes_to_95_success": _paper_cut(s, "episodes_to_95_success"),
        }
        for s in PAPER_TABLE_I
    },
    "Ottawa": {"episodes": 1 - 1000 / 1750, "energy": 0.4739},
    "Rosslyn": {"episodes": 1 - 1106 / 1648, "energy": 0.3697},
}
"""The paper's transfer savings, ``1 - transfer / DDQN`` (Table I, and its text for the
ray-traced cities): single runs, one base city, its own learner."""


def paper_reductions_text() -> str:
    """The paper's savings in one sentence, for a table's foot."""
    items = PAPER_REDUCTIONS.items()
    return (
        "The paper (single runs, one base city, its own learner): episodes to convergence "
        + ", ".join(f"{c} {100 * p['episodes']:.0f} % fewer" for c, p in items)
        + "; energy "
        + ", ".join(f"{c} {100 * p['energy']:.0f} % less" for c, p in items)
        + "."
    )


MEDIANS = ("initial_success_rate", "initial_optimality_gap", "success_rate", "optimality_gap")
"""The metrics of a run that are a score (median over the runs that have one, bootstrap CI)."""
TIMES = (
    "episodes_to_gap_50pct",
    "episodes_to_gap_25pct",
    "episodes_to_gap_15pct",
    "convergence_episode",
    "convergence_time_s",
    "episodes_to_95_success",
    "energy_wh",
    "energy_wh_per_km2",
)
"""The metrics of a run that are a time to an event (Kaplan-Meier median, censored)."""
REDUCED = (
    "episodes_to_gap_25pct",
    "convergence_episode",
    "convergence_time_s",
    "energy_wh",
    "episodes_to_95_success",
)
"""The times whose transfer-vs-scratch reduction the report gives."""


def quick_config(config: TrainConfig) -> TrainConfig:
    """The CI-sized variant: tiny budgets, small evaluation set (not for reported figures)."""
    return config.override(
        max_episodes=16,
        eval_every_episodes=16,
        eval_episodes=20,
        num_envs=16,
        learning_starts=500,
        buffer_size=20_000,
    )


def event_times(runs: list[dict[str, Any]], name: str) -> tuple[np.ndarray, np.ndarray]:
    """Per run summary, seeds in order: the time of the event ``name`` (one of
    :data:`TIMES`) and whether it happened. A run that never got there is censored where it
    stopped: its episodes, training time or energy then. ``episodes_to_gap_25pct``: the first
    evaluation with success >= 95 % and a gap <= 25 %; ``convergence_*`` and ``energy_wh*``:
    to convergence; ``episodes_to_95_success``: the trailing-100 training success."""
    if name == "episodes_to_95_success":
        at = [r.get(name) for r in runs]
        stopped = [r["episodes"] if t is None else t for r, t in zip(runs, at, strict=True)]
        return np.array(stopped, dtype=float), np.array([t is not None for t in at])
    if name.startswith("episodes_to_gap_"):
        gap = int(name.removeprefix("episodes_to_gap_").removesuffix("pct")) / 100
        ev = milestone_events(runs, gap)
        return ev["episodes"], ev["observed"]
    ev = milestone_events(runs, runs[0].get("gap_threshold", RunConfig.gap_threshold))
    unit = {"convergence_episode": "episodes", "convergence_time_s": "time_s"}.get(
        name, "energy_wh"
    )
    times = ev[unit]
    if name == "energy_wh_per_km2":
        times = times / np.array([_area_km2(r) for r in runs])
    return times, ev["observed"]


def _area_km2(summary: dict[str, Any]) -> float:
    """The area of a run's city (summaries from before the key existed: from its energies)."""
    if "area_km2" in summary:
        return float(summary["area_km2"])
    return summary["energy_wh"] / summary["energy_wh_per_km2"]


def run_dir(out: Path, scenario: str, kind: str, seed: int) -> Path:
    """Where one run of the experiment writes its outputs."""
    return out / "runs" / f"{scenario}-{kind}-seed{seed}"


def train_or_keep(path: Path, config: TrainConfig, parent: SavedModel | None) -> SavedModel:
    """Train into ``path``, or keep the run already there (a resumed experiment), which must
    have flown the same map error (:class:`UserError` otherwise: one table, one world)."""
    if (path / "summary.json").is_file() and (path / "model.safetensors").is_file():
        kept = load_model(path / "model.safetensors")
        check_same_map_error(path, TrainConfig.from_dict(kept.config), config)
        return kept
    result = train(config, parent, progress=False)
    write_outputs(result, path)
    return result.model


MAP_ERROR_FIELDS = ("map_error_db", "map_error_corr_m", "map_error_seed")
"""The env settings of the map error (:class:`~uavoran.env.config.EnvConfig`)."""


def check_same_map_error(path: Path, kept: TrainConfig, wanted: TrainConfig) -> None:
    """Refuse to keep the run at ``path`` (its config ``kept``) in a study that flies another
    map error than it did (``wanted``)."""
    was = {n: getattr(kept.env, n) for n in MAP_ERROR_FIELDS}
    now = {n: getattr(wanted.env, n) for n in MAP_ERROR_FIELDS}
    if was != now:
        raise UserError(
            f"{path} flew the map error {was}, this study flies {now}: use another --out (or "
            "the same --map-error-* options) so that one table holds one world"
        )


def paper_run(out_dir: str, scenario: str, kind: str, seed: int, config: dict[str, Any]) -> None:
    """One run of the experiment into :func:`run_dir` (one already there is kept): ``base`` or
    a target from scratch (``kind`` ``scratch``), or a target by transfer from that seed's
    ``base`` model (``transfer``, which must be there). Takes plain values: a runner's task."""
    out, base_cfg = Path(out_dir), TrainConfig.from_dict(config)
    cfg = scenario_config(base_cfg, scenario).override(seed=seed)
    parent = None
    if kind == "transfer":
        parent = load_model(run_dir(out, "base", "scratch", seed) / "model.safetensors")
    train_or_keep(run_dir(out, scenario, kind, seed), cfg, parent)


def paper_runs(seeds: int, config: TrainConfig, targets: tuple[str, ...]) -> list[Run]:
    """The experiment's runs: per seed ``base`` from scratch, then each target from scratch
    and by transfer from that seed's ``base`` (which it waits for)."""
    plain = config.to_dict()
    runs = []
    for seed in range(seeds):
        base = run_dir(Path(), "base", "scratch", seed).name
        runs.append(Run(base, seed, "base", paper_run, ("base", "scratch", seed, plain)))
        for scenario in targets:
            for kind in ("scratch", "transfer"):
                runs.append(
                    Run(
                        run_dir(Path(), scenario, kind, seed).name,
                        seed,
                        scenario,
                        paper_run,
                        (scenario, kind, seed, plain),
                        needs=(base,) if kind == "transfer" else (),
                    )
                )
    return runs


def study_config(config: TrainConfig) -> TrainConfig:
    """A study run's config: one CPU thread, the evaluations in the training process (a task
    holds one CPU, and a run scored in the foreground is the same run wherever it ran)."""
    return config.override(torch_threads=1, eval_in_background=False)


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
    address: str | None = None,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """Run every training, each a task of ``runner`` (default: Ray, on the cluster at
    ``address`` or ``RAY_ADDRESS``, else a local Ray with ``jobs`` CPUs; one CPU and one
    thread per run), then write ``table.md``, ``table.csv`` and the plots from the runs'
    outputs. Runs already in ``out_dir`` are kept, so an interrupted experiment resumes."""
    out = Path(out_dir)
    base_cfg = config or default_config()
    if quick:
        base_cfg = quick_config(base_cfg)
    check_same_learner(out, base_cfg)
    base_cfg = study_config(base_cfg)
    runs = paper_runs(seeds, base_cfg, tuple(targets))
    run_all(out, runs, runner or RayRunner(address, jobs), "experiment paper", progress)
    return write_report(out, seeds, targets, quick, budget=base_cfg.run.max_episodes)


def write_report(
    out: Path, seeds: int, targets: tuple[str, ...], quick: bool, budget: int | None = None
) -> dict[str, Any]:
    """Table I (:func:`report_rows`, :func:`write_table`) and the plots from the runs'
    ``summary.json`` and ``episodes.csv``; ``budget``: the runs' episode budget, for the
    table's header. The JSON report (``summary.json``) holds the rows."""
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
    rows = report_rows(summaries)
    prior = _learner(summaries[("base", "scratch")][0])
    write_table(rows, out, quick, prior, budget)
    plot_reward_bands(
        {f"{s} {k}": r for (s, k), r in returns.items() if s != "base"}, out / "reward_curves.png"
    )
    by = {(r["scenario"], r["method"]): r for r in rows}

    def energy(row: dict[str, Any]) -> float:
        # the KM median, or where it is not reached the longest run's (which it lies past)
        median = row["energy_wh_per_km2"]
        return row["energy_wh_per_km2_bound"] if median is None else median

    plot_energy_bars(
        {s: {k: energy(by[(s, k)]) for k in ("scratch", "transfer")} for s in targets},
        out / "energy.png",
        method=rows[0]["energy_method"],
    )
    summary = {
        "seeds": seeds,
        "quick": quick,
        "budget": budget,
        "straight_prior": prior,
        "rows": rows,
        "files": {
            n: str(out / n) for n in ("table.md", "table.csv", "reward_curves.png", "energy.png")
        },
    }
    (out / "summary.json").write_text(strict_json(summary, indent=2))
    return summary


def report_rows(summaries: dict[tuple[str, str], list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per ``(scenario, method)`` of ``summaries`` (each list: the run summaries,
    seeds in order, so seed ``k`` of ``transfer`` pairs with seed ``k`` of ``scratch``):

    * a score ``m`` of :data:`MEDIANS`: ``m`` the median over the runs that have one (the
      initial gap needs an episode that reached its target), ``m_ci95`` its 95 % bootstrap CI,
      ``m_n`` how many runs have one;
    * a time ``m`` of :data:`TIMES`: ``m`` its Kaplan-Meier median (None where fewer than half
      got there), ``m_ci95`` its 95 % bootstrap CI (a None end lies past the longest run),
      ``m_reached`` the runs that got there, ``m_bound`` the longest run, which a median not
      reached lies past;
    * for ``transfer``, ``m_reduction`` for each of :data:`REDUCED`: ``1 - transfer /
      scratch`` of the medians, its 95 % paired bootstrap CI and its kind (``=``, or ``>=``/
      ``<=`` where it is a bound; :func:`uavoran.studies.survival.bootstrap_reduction`).
    """
    rng = np.random.default_rng(0)
    rows = []
    for (scenario, kind), runs in summaries.items():
        row: dict[str, Any] = {"scenario": scenario, "method": kind, "seeds": len(runs)}
        row["converged_runs"] = sum(bool(r["converged"]) for r in runs)
        for m in MEDIANS:
            values = [r.get(m) for r in runs]
            median, low, high = median_ci(values, rng)
            row[m], row[f"{m}_ci95"] = median, (low, high)
            row[f"{m}_n"] = sum(v is not None and bool(np.isfinite(v)) for v in values)
        for m in TIMES:
            times, observed = event_times(runs, m)
            median, low, high = km_median_ci(times, observed, rng)
            row[m], row[f"{m}_ci95"] = median, (low, high)
            row[f"{m}_reached"], row[f"{m}_bound"] = int(observed.sum()), float(times.max())
        if kind == "transfer" and (scenario, "scratch") in summaries:
            scratch = summaries[(scenario, "scratch")]
            if len(scratch) != len(runs):
                raise UserError(f"{scenario}: {len(runs)} transfer runs, {len(scratch)} scratch")
            for m in REDUCED:
                row[f"{m}_reduction"] = bootstrap_reduction(
                    event_times(runs, m), event_times(scratch, m), rng
                )
        row["energy_method"] = runs[0]["energy_method"]
        rows.append(row)
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """``rows`` as CSV: the union of their keys, a tuple or list as its JSON."""
    flat = [
        {k: (json.dumps(v) if isinstance(v, tuple | list) else v) for k, v in r.items()}
        for r in rows
    ]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in flat for k in r)))
        writer.writeheader()
        writer.writerows(flat)


def _cell(row: dict[str, Any], key: str, digits: int) -> str:
    """A metric of a row as its table cell (:func:`report_rows` says what the keys hold)."""
    if key in TIMES:
        return format_km(
            row[key],
            row[f"{key}_ci95"],
            row[f"{key}_bound"],
            row[f"{key}_reached"],
            row["seeds"],
            digits,
        )
    if key == "converged_runs":
        return f"{row[key]}/{row['seeds']}"
    text = format_ci((row[key], *row[f"{key}_ci95"]), digits)
    n = row[f"{key}_n"]
    return text + (f" ({n}/{row['seeds']} runs)" if n < row["seeds"] and n else "")


TABLE_ROWS = (
    ("runs converged (success >= 95 % and gap <= 10 %), n/N", "converged_runs", 0),
    ("greedy success at episode 0 (zero-shot), median [95 % CI]", "initial_success_rate", 3),
    (
        "optimality gap at episode 0, failures charged, median [95 % CI]",
        "initial_optimality_gap",
        3,
    ),
    ("episodes to gap <= 50 %, KM median [95 % CI] (n reached / N)", "episodes_to_gap_50pct", 0),
    ("episodes to gap <= 25 %, KM median [95 % CI] (n reached / N)", "episodes_to_gap_25pct", 0),
    ("episodes to gap <= 15 %, KM median [95 % CI] (n reached / N)", "episodes_to_gap_15pct", 0),
    (
        "episodes to convergence (gap <= 10 %), KM median [95 % CI] (n converged / N)",
        "convergence_episode",
        0,
    ),
    (
        "training time to convergence (s), KM median [95 % CI] (n converged / N)",
        "convergence_time_s",
        1,
    ),
    (
        "episodes to 95 % training success, KM median [95 % CI] (n reached / N)",
        "episodes_to_95_success",
        0,
    ),
    ("energy to convergence (Wh), KM median [95 % CI] (n converged / N)", "energy_wh", 4),
    (
        "energy to convergence per 1000 x 1000 m (Wh), KM median [95 % CI] (n converged / N)",
        "energy_wh_per_km2",
        4,
    ),
    ("final greedy success, median [95 % CI]", "success_rate", 3),
    ("final optimality gap, median [95 % CI]", "optimality_gap", 3),
)
"""The rows of ``table.md``: label, key of :func:`report_rows`, decimals."""
REDUCTION_COLUMNS = (
    ("episodes to gap <= 25 %", "episodes_to_gap_25pct", None),
    ("episodes to convergence", "convergence_episode", "episodes"),
    ("time to convergence", "convergence_time_s", "time"),
    ("energy to convergence", "energy_wh", "energy"),
    ("episodes to 95 % training success", "episodes_to_95_success", "episodes_to_95_success"),
)
"""The columns of the reductions: label, key of :data:`REDUCED`, key of the paper's."""


def write_table(
    rows: list[dict[str, Any]],
    out: Path,
    quick: bool,
    straight_prior: bool = True,
    budget: int | None = None,
) -> None:
    """``table.md`` (Table I layout, then the reductions, the paper's figures beside) and
    ``table.csv`` from :func:`report_rows`; ``straight_prior`` says which learner the runs used
    (``experiment paper --no-prior``: without), ``budget`` their episode budget."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "table.csv")
    by = {(r["scenario"], r["method"]): r for r in rows}
    scenarios = [s for s in dict.fromkeys(r["scenario"] for r in rows) if s != "base"]
    seeds = rows[0]["seeds"]
    lines = [
        "# Table I: Dueling DDQN with multi-step returns (from scratch) vs transfer learning",
        "",
        f"{seeds} seeds, paired: each seed's transfer starts from that seed's `base` model;"
        + (f" up to {budget} episodes per run," if budget else "")
        + " every run stops at convergence (greedy success >= 95 % and gap <= 10 %)."
        + (" QUICK RUN: not for reporting." if quick else ""),
        "Episodes, time and energy to a milestone: Kaplan-Meier (KM) medians over the seeds,"
        " 95 % bootstrap CIs in brackets; a run that never got there is censored where it"
        " stopped (its budget), never dropped; `>= X`: fewer than half got there (or, for a CI"
        " end, too few in the resamples), so it lies past X, the longest run;"
        " `(n reached / N)` counts the runs that got there. Scores: medians over the runs, 95 %"
        " bootstrap CIs (the gap at episode 0 over the runs whose policy reached a target then,"
        " `(k/N runs)` where not all did). Paper: its Table I.",
        f"Energy: {rows[0]['energy_method']}.",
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
    for label, key, digits in TABLE_ROWS:
        cells = []
        for s in scenarios:
            for k in ("scratch", "transfer"):
                r = by.get((s, k))
                cells.append("" if r is None else _cell(r, key, digits))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    base = by.get(("base", "scratch"))
    if base is not None:
        lines += [
            "",
            f"`base` (the parents): {base['converged_runs']}/{base['seeds']} converged; episodes"
            " to convergence, KM median [95 % CI] (n converged / N): "
            + _cell(base, "convergence_episode", 0)
            + "; training time to convergence (s): "
            + _cell(base, "convergence_time_s", 1)
            + ".",
        ]
    lines += [
        "",
        "## Transfer against scratch: reductions (1 - transfer / scratch, KM medians)",
        "",
        "95 % paired bootstrap CIs in brackets (the seeds resampled, the same in both arms). A"
        " median not reached is taken as its arm's longest run (the budget, for episodes):"
        " `>=` marks a lower bound (scratch did not get there), `<=` an upper bound (transfer"
        " did not); n/a: neither did. A CI that contains 0 is inside the seed spread. The"
        " paper's rows: its single runs (Table I; its text for the ray-traced cities).",
        "",
        "| scenario | " + " | ".join(label for label, _, _ in REDUCTION_COLUMNS) + " |",
        "|---" * (1 + len(REDUCTION_COLUMNS)) + "|",
    ]
    for s in scenarios:
        r = by.get((s, "transfer"))
        if r is None or f"{REDUCED[0]}_reduction" not in r:
            continue
        cells = [format_ci(r[f"{key}_reduction"], 1, pct=True) for _, key, _ in REDUCTION_COLUMNS]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    for city, cuts in PAPER_REDUCTIONS.items():
        cells = [
            "" if paper is None or paper not in cuts else f"{100 * cuts[paper]:.1f} %"
            for _, _, paper in REDUCTION_COLUMNS
        ]
        lines.append(f"| paper: {city} | " + " | ".join(cells) + " |")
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
