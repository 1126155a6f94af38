"""``uavoran experiment transfer``: does transfer pay? Paired arms, censored milestones, CIs.

In every held-out city and for every seed, each arm trains for the same fixed budget of
episodes (it does not stop at convergence), is scored on the same evaluation set every
``eval_every_episodes``, and its final model flies the same held-out episodes. The arms differ
only in where the network starts and, for the paper's learner, in what it is:

* ``scratch``: the best learner from scratch (the default: patch observation, position grid,
  straight-flight prior);
* ``base``: the same learner transferred from a model it trained in ``base`` (the paper's
  protocol, one base city; the parent has the same seed);
* ``generalist``: transfer from the shipped generalist (:mod:`uavoran.model.generalist`);
* ``paper-scratch`` and ``paper-base``: the paper's learner (position observation, eq. 7
  reward, no prior, no grid) from scratch and by transfer from its own ``base`` model.

Metrics (Taylor & Stone's): the jumpstart (greedy success and gap at episode 0); episodes,
training time and energy to a gap <= 50 %, <= 25 % and to convergence (success >= 95 % each
time, and gap <= 10 % for convergence), as Kaplan-Meier medians with bootstrap CIs, a run
that never got there being censored at its budget, never dropped; the area under the gap
curve; the final gap on held-out episodes. Reductions against ``scratch`` come with 95 %
paired bootstrap CIs (seeds resampled together). The statistics are
:mod:`uavoran.studies.survival`'s, as ``experiment paper``'s are. Every run is a task
(:mod:`uavoran.studies.runner`: on Ray, one CPU each); runs already written are kept, so a study
resumes.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.agent.config import RunConfig, TrainConfig
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.record import Evaluation
from uavoran.agent.transfer import default_config, transfer_config
from uavoran.env.config import EnvConfig
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel
from uavoran.model.generalist import load_model_ref
from uavoran.model.policy import GreedyPolicy
from uavoran.studies.experiment import paper_reductions_text, run_dir, train_or_keep, write_csv
from uavoran.studies.runner import RayRunner, Run, Runner, run_all
from uavoran.studies.survival import (
    bootstrap_reduction,
    format_ci,
    format_km,
    kaplan_meier,
    km_median_ci,
    median_ci,
    milestone_events,
)

CITIES = ("env1", "env2", "munich", "etoile")
ARMS = ("scratch", "base", "generalist", "paper-scratch", "paper-base")
PARENTS = {"base": "scratch", "paper-base": "paper-scratch"}
"""The arms that transfer from a model trained in ``base``, and the arm whose learner that is."""
MILESTONES = {"gap50": 0.5, "gap25": 0.25, "converged": RunConfig.gap_threshold}
HELD_OUT_SEED = 777
"""Seed of the held-out episodes (the evaluation set's is 12345)."""


def paper_config(scenario: str, **overrides: Any) -> TrainConfig:
    """The paper's learner: position observation, eq. 7 reward, a plain dueling MLP."""
    env = EnvConfig(scenario=scenario, observation="position")
    config = TrainConfig(env=env).override(straight_prior=False, grid_levels=())
    return config.override(**overrides)


def _learner(
    arm: str, scenario: str, run: dict[str, Any], env: Mapping[str, Any] | None = None
) -> TrainConfig:
    config = (paper_config if arm.startswith("paper") else default_config)(scenario, **run)
    return with_env(config, env)


def with_env(config: TrainConfig, env: Mapping[str, Any] | None) -> TrainConfig:
    """``config`` with the env settings ``env`` (:class:`EnvConfig` fields: the study's map
    error, the same in every run and city), if any."""
    return replace(config, env=replace(config.env, **env)) if env else config


def run_settings(budget: int, quick: bool) -> dict[str, Any]:
    """What every target run shares: the fixed budget, no early stop, the evaluations."""
    # one CPU thread, the evaluations in the training process: a task holds one CPU, and a run
    # scored in the foreground is the same run wherever it ran
    run = {"max_episodes": budget, "stop_on_convergence": False}
    run |= {"torch_threads": 1, "eval_in_background": False}
    if quick:
        run |= {
            "eval_every_episodes": 8,
            "eval_episodes": 20,
            "num_envs": 8,
            "learning_starts": 200,
            "buffer_size": 20_000,
        }
    return run


def train_parent(
    out: Path,
    arm: str,
    seed: int,
    budget: int,
    quick: bool,
    env: Mapping[str, Any] | None = None,
) -> SavedModel:
    """The ``base`` model a transferring arm starts from (or the one already trained): its
    learner, trained to convergence in ``base`` as in the paper, within twice the budget."""
    run = {"seed": seed, **run_settings(budget, quick)}
    run |= {"max_episodes": 2 * budget, "stop_on_convergence": True}
    config = _learner(PARENTS[arm], "base", run, env)
    return train_or_keep(run_dir(out, "base", PARENTS[arm], seed), config, None)


def run_one(
    out_dir: str,
    city: str,
    arm: str,
    seed: int,
    budget: int,
    quick: bool,
    env: Mapping[str, Any] | None = None,
) -> str:
    """One run of the study (its parent first, if it transfers from ``base``), scored on the
    held-out episodes; ``env``: env settings of every run (the map error). Outputs go to
    :func:`uavoran.studies.experiment.run_dir`; a run already there is kept. Takes and
    returns plain values: a runner's task."""
    out = Path(out_dir)
    run = {"seed": seed, **run_settings(budget, quick)}
    parent = train_parent(out, arm, seed, budget, quick, env) if arm in PARENTS else None
    if arm == "generalist":
        parent = load_model_ref("generalist")
        config = with_env(transfer_config(parent, city, **run), env)
    else:
        config = _learner(arm, city, run, env)
    path = run_dir(out, city, arm, seed)
    model = train_or_keep(path, config, parent)
    held_out = path / "heldout.json"
    if not held_out.is_file():
        episodes = 20 if quick else 500
        eval_set = EvaluationSet(config.env, episodes, HELD_OUT_SEED)
        result, _ = eval_set.evaluate(GreedyPolicy(model).actions)
        held_out.write_text(strict_json(result.to_dict() | {"episodes": episodes}))
    return str(path)


def parent_run(
    out_dir: str,
    arm: str,
    seed: int,
    budget: int,
    quick: bool,
    env: Mapping[str, Any] | None = None,
) -> None:
    """:func:`train_parent` with plain values: a runner's task."""
    train_parent(Path(out_dir), arm, seed, budget, quick, env)


def study_runs(
    seeds: int,
    cities: tuple[str, ...],
    arms: tuple[str, ...],
    budget: int,
    quick: bool,
    env: Mapping[str, Any] | None = None,
) -> list[Run]:
    """The study's runs: per seed, the ``base`` parents its transferring arms start from
    (one per learner), then every city and arm, a transfer after its parent."""
    runs: list[Run] = []
    for seed in range(seeds):
        parents: dict[str, str] = {}
        for arm in arms:
            if arm in PARENTS:
                name = run_dir(Path(), "base", PARENTS[arm], seed).name
                if name not in parents.values():
                    args = (arm, seed, budget, quick, dict(env or {}))
                    runs.append(Run(name, seed, "base", parent_run, args))
                parents[arm] = name
        for city in cities:
            for arm in arms:
                runs.append(
                    Run(
                        run_dir(Path(), city, arm, seed).name,
                        seed,
                        city,
                        run_one,
                        (city, arm, seed, budget, quick, dict(env or {})),
                        needs=(parents[arm],) if arm in parents else (),
                        done_files=("summary.json", "model.safetensors", "heldout.json"),
                    )
                )
    return runs


# ----------------------------------------------------------------------------- statistics
def gap_curve(evaluations: list[Evaluation], success_threshold: float) -> np.ndarray:
    """The gap at each evaluation, 1 (capped) where success was under the threshold."""
    return np.array(
        [
            min(e.optimality_gap, 1.0) if e.success_rate >= success_threshold else 1.0
            for e in evaluations
        ]
    )


# ----------------------------------------------------------------------------- the report
def load_runs(out: Path, city: str, arm: str, seeds: int) -> list[dict[str, Any]]:
    """The summaries (with their held-out scores) of one city and arm, seeds in order."""
    runs = []
    for seed in range(seeds):
        path = run_dir(out, city, arm, seed)
        summary = json.loads((path / "summary.json").read_text())
        summary["held_out"] = json.loads((path / "heldout.json").read_text())
        runs.append(summary)
    return runs


def study_rows(
    runs: Mapping[tuple[str, str], list[dict[str, Any]]], budget: int
) -> list[dict[str, Any]]:
    """One row per city and arm of ``runs`` (:func:`load_runs`, keyed by city and arm, in
    order; every city has ``scratch``): every metric, and each reduction against ``scratch``.
    A time to a milestone ``m`` (``gap50``, ``gap25``, ``converged``) in ``unit``
    (``episodes``, ``time_s``, ``energy_wh``) is ``{m}_{unit}``, its Kaplan-Meier median (None:
    not reached), with ``{m}_{unit}_ci95`` (a None end: past the longest run) and
    ``{m}_{unit}_bound`` (the longest run, which an unreached median lies past); ``{m}_runs``
    counts the runs that got there."""
    rng = np.random.default_rng(0)
    ci_rng = np.random.default_rng(1)
    rows = []
    for (city, arm), arm_runs in runs.items():
        scratch = {m: milestone_events(runs[(city, "scratch")], g) for m, g in MILESTONES.items()}
        seeds = len(arm_runs)
        row: dict[str, Any] = {"city": city, "arm": arm, "seeds": seeds, "budget": budget}
        first = [r["evaluations"][0] for r in arm_runs]
        for key in ("success_rate", "optimality_gap"):
            row[f"jumpstart_{key}"] = median_ci([e[key] for e in first], rng)
        for m, gap in MILESTONES.items():
            ev = milestone_events(arm_runs, gap)
            row[f"{m}_runs"] = int(ev["observed"].sum())
            for unit in ("episodes", "time_s", "energy_wh"):
                median, low, high = km_median_ci(ev[unit], ev["observed"], ci_rng)
                row[f"{m}_{unit}"] = median
                row[f"{m}_{unit}_ci95"] = (low, high)
                row[f"{m}_{unit}_bound"] = float(ev[unit].max())
                if arm != "scratch":
                    limit = budget if unit == "episodes" else float(scratch[m][unit].max())
                    row[f"{m}_{unit}_reduction"] = bootstrap_reduction(
                        (ev[unit], ev["observed"]),
                        (scratch[m][unit], scratch[m]["observed"]),
                        rng,
                        limit,
                    )
        row["gap_auc"] = median_ci(
            [
                float(gap_curve([Evaluation(**e) for e in r["evaluations"]], 0.95).mean())
                for r in arm_runs
            ],
            rng,
        )
        for key in ("success_rate", "optimality_gap"):
            row[f"held_out_{key}"] = median_ci([r["held_out"][key] for r in arm_runs], rng)
        rows.append(row)
    return rows


def _km_cell(row: dict[str, Any], m: str, unit: str, digits: int) -> str:
    name = f"{m}_{unit}"
    return format_km(
        row[name], row[f"{name}_ci95"], row[f"{name}_bound"], row[f"{m}_runs"], row["seeds"], digits
    )


def write_study_table(rows: list[dict[str, Any]], out: Path, meta: dict[str, Any]) -> None:
    """``table.md`` (with the paper's figures beside) and ``table.csv``."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "table.csv")
    budget = rows[0]["budget"]
    km = "KM median [95 % CI] (n reached / N)"
    lines = [
        "# Transfer study: paired arms in held-out cities",
        "",
        f"{meta['seeds']} paired seeds per arm and city, a fixed budget of {budget} episodes"
        " per run (no early stop), the same evaluation set in every arm of a city."
        + (" QUICK RUN: not for reporting." if meta["quick"] else ""),
        "Jumpstart, gap AUC and held-out scores: medians over the seeds, 95 % bootstrap CIs in"
        " brackets. Episodes, time and energy to a milestone (greedy success >= 95 % and a gap"
        " at most the one named): Kaplan-Meier (KM) medians over the seeds, a run that never got"
        " there censored at its budget, never dropped; `>= X`: fewer than half got there (or,"
        " for a CI end, too few in the resamples), so it lies past X, the longest run;"
        " `(n reached / N)` counts the runs that got there.",
        f"Energy: {meta['energy_method']}. Machine speed index: {meta['speed_index']:.0f}"
        " updates/s (the fixed torch loop of `uavoran.speed`).",
        "",
        "| city | arm | jumpstart success | jumpstart gap |"
        f" episodes to gap <= 50 %, {km} | episodes to gap <= 25 %, {km} |"
        f" episodes to convergence (gap <= 10 %), {km} | time to convergence (s), {km} |"
        f" energy to convergence (Wh), {km} | gap AUC | held-out gap at the budget |"
        " held-out success |",
        "|---" * 12 + "|",
    ]
    for r in rows:
        cells = [
            r["city"],
            r["arm"],
            format_ci(r["jumpstart_success_rate"]),
            format_ci(r["jumpstart_optimality_gap"]),
        ]
        cells += [_km_cell(r, m, "episodes", 0) for m in MILESTONES]
        cells += [
            _km_cell(r, "converged", "time_s", 1),
            _km_cell(r, "converged", "energy_wh", 4),
            format_ci(r["gap_auc"]),
            format_ci(r["held_out_optimality_gap"]),
            format_ci(r["held_out_success_rate"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Reductions against `scratch` (1 - arm / scratch, Kaplan-Meier medians)",
        "",
        "95 % paired bootstrap CIs (the same seeds resampled in both arms). A median not reached"
        " is taken as the budget (time and energy: the longest `scratch` run): `>=` marks a"
        " lower bound (`scratch` did not get there), `<=` an upper bound (the arm did not);"
        " n/a: neither did. A CI that contains 0 is inside the seed spread.",
        "",
        "| city | arm | episodes to gap <= 25 % | episodes to convergence |"
        " time to convergence | energy to convergence |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["arm"] == "scratch":
            continue
        cells = [
            r["city"],
            r["arm"],
            format_ci(r["gap25_episodes_reduction"], 1, pct=True),
            format_ci(r["converged_episodes_reduction"], 1, pct=True),
            format_ci(r["converged_time_s_reduction"], 1, pct=True),
            format_ci(r["converged_energy_wh_reduction"], 1, pct=True),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", paper_reductions_text()]
    if meta.get("break_even"):
        lines += ["", meta["break_even"]]
    (out / "table.md").write_text("\n".join(lines) + "\n")


def break_even(rows: list[dict[str, Any]], generalist: SavedModel) -> str | None:
    """How many new cities the generalist's pre-training energy takes to pay back, from the
    median saving in energy to convergence per city (None without both arms)."""
    by = {(r["city"], r["arm"]): r for r in rows}
    cost = generalist.metrics.get("total_energy_wh")
    pairs = [
        (by[(c, "scratch")]["converged_energy_wh"], by[(c, "generalist")]["converged_energy_wh"])
        for c in dict.fromkeys(r["city"] for r in rows)
        if (c, "scratch") in by and (c, "generalist") in by
    ]
    if not pairs or cost is None:
        return None
    head = (
        f"The generalist's pre-training took {cost:.3f} Wh ({generalist.metrics.get('episodes')} "
    )
    head += "episodes). "
    measured = [s - g for s, g in pairs if s is not None and g is not None]
    if len(measured) < len(pairs):
        return head + (
            f"It cannot be said to pay back: in {len(pairs) - len(measured)} of {len(pairs)} "
            "cities one arm or both did not converge in most runs within the budget, so no "
            "saving of energy to convergence was measured there."
        )
    saving = float(np.median(measured))
    if saving <= 0:
        return head + f"It does not pay back: the median saving per city is {saving:.4f} Wh."
    return head + (
        f"The median saving per new city is {saving:.4f} Wh of energy to convergence, so it "
        f"pays for itself after {int(np.ceil(cost / saving))} new cities."
    )


def plot_study(rows_runs: dict[tuple[str, str], list[dict[str, Any]]], out: Path) -> list[Path]:
    """``km.png`` (the share of runs not yet converged, per city) and ``gap_curves.png``
    (median gap with the inter-quartile band, per city and arm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cities = list(dict.fromkeys(c for c, _ in rows_runs))
    files = []
    for name, draw in (("km.png", _draw_km), ("gap_curves.png", _draw_gaps)):
        fig, axes = plt.subplots(
            1, len(cities), figsize=(4 * len(cities), 3.6), dpi=100, squeeze=False
        )
        for ax, city in zip(axes[0], cities, strict=True):
            for (c, arm), runs in rows_runs.items():
                if c == city:
                    draw(ax, arm, runs)
            ax.set_title(city)
            ax.grid(alpha=0.3)
            ax.set_xlabel("training episode")
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / name)
        plt.close(fig)
        files.append(out / name)
    return files


def _draw_km(ax: Any, arm: str, runs: list[dict[str, Any]]) -> None:
    ev = milestone_events(runs, RunConfig.gap_threshold)
    steps, survival = kaplan_meier(ev["episodes"], ev["observed"])
    budget = max(r["episodes"] for r in runs)
    x = np.concatenate([[0.0], np.repeat(steps, 2), [budget]])
    y = np.concatenate([[1.0, 1.0], np.repeat(survival, 2)])[: len(x)]
    ax.plot(x, y, label=f"{arm} ({int(ev['observed'].sum())}/{len(runs)})")
    ax.set_ylabel("share not yet converged")
    ax.set_ylim(-0.02, 1.02)


def _draw_gaps(ax: Any, arm: str, runs: list[dict[str, Any]]) -> None:
    curves = [gap_curve([Evaluation(**e) for e in r["evaluations"]], 0.95) for r in runs]
    n = min(len(c) for c in curves)
    episodes = [e["episode"] for e in runs[0]["evaluations"][:n]]
    stack = np.stack([c[:n] for c in curves])
    (line,) = ax.plot(episodes, np.median(stack, axis=0), label=arm)
    low, high = np.percentile(stack, [25, 75], axis=0)
    ax.fill_between(episodes, low, high, alpha=0.2, color=line.get_color())
    ax.set_ylabel("optimality gap (1 = under 95 % success)")
    ax.set_ylim(0.0, 1.02)


def run_transfer_study(
    seeds: int,
    out_dir: str | Path,
    *,
    cities: tuple[str, ...] = CITIES,
    arms: tuple[str, ...] = ARMS,
    budget: int = 3000,
    quick: bool = False,
    jobs: int = 1,
    progress: bool = True,
    address: str | None = None,
    runner: Runner | None = None,
    env_settings: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Every run, each a task of ``runner`` (default: Ray, on the cluster at ``address`` or
    ``RAY_ADDRESS``, else a local Ray with ``jobs`` CPUs; one CPU and one thread per run),
    then the table and plots from the runs' outputs in ``out_dir``. ``env_settings``:
    :class:`EnvConfig` fields every run flies with (the command line's map error)."""
    from uavoran.speed import speed_index

    if "scratch" not in arms:
        raise UserError("the study compares every arm with 'scratch': include it in --arms")
    unknown = sorted(set(arms) - set(ARMS))
    if unknown:
        raise UserError(f"unknown arms {unknown}; known: {', '.join(ARMS)}")
    if "base" in cities:
        raise UserError("'base' is where the parents train, not a held-out city: leave it out")
    out = Path(out_dir)
    index = speed_index()
    work = study_runs(seeds, tuple(cities), tuple(arms), budget, quick, env_settings)
    run_all(out, work, runner or RayRunner(address, jobs), "experiment transfer", progress)
    runs = {(c, a): load_runs(out, c, a, seeds) for c in cities for a in arms}
    rows = study_rows(runs, budget)
    meta: dict[str, Any] = {
        "seeds": seeds,
        "quick": quick,
        "speed_index": index,
        "energy_method": runs[(cities[0], "scratch")][0]["energy_method"],
    }
    if "generalist" in arms:
        meta["break_even"] = break_even(rows, load_model_ref("generalist"))
    write_study_table(rows, out, meta)
    plots = plot_study(runs, out)
    summary = meta | {
        "rows": rows,
        "files": {p.name: str(p) for p in [out / "table.md", out / "table.csv", *plots]},
    }
    (out / "summary.json").write_text(strict_json(summary))
    return summary
