"""``uavoran experiment transfer``: does transfer pay? Paired arms, censored milestones, paired
tests.

In every held-out city and for every seed, each arm trains for the same fixed budget of
episodes (it does not stop at convergence), is scored on the same evaluation set every
:data:`EVAL_EVERY_EPISODES`, and its final policy flies the same held-out episodes. By default
the map the UAV is given is wrong (:data:`DEFAULT_MAP_ERROR`: 6 dB at 50 m), as every real
radio map is; ``--map-error-db 0`` gives the exact map. The arms differ only in where the
learner starts and, for the paper's learner and the planning network, in what it is:

* ``scratch``: the best learner from scratch (the default: patch observation, position grid,
  straight-flight prior);
* ``base``: the same learner transferred from a model it trained in ``base`` (the paper's
  protocol, one base city; the parent has the same seed);
* ``mlp-generalist``: transfer from the shipped MLP generalist (:mod:`uavoran.model.generalist`);
* ``planning``: the reward-only fine-tune of the shipped (planning) generalist
  (:mod:`uavoran.agent.finetune`); ``planning-rl`` the same of the planning network
  pre-trained by reward alone (no teacher: the ablation of what the teacher buys);
* ``paper-scratch`` and ``paper-base``: the paper's learner (position observation, eq. 7
  reward, no prior, no grid) from scratch and by transfer from its own ``base`` model;
* ``sb3-dqn``: Stable-Baselines3's DQN from scratch in ``scratch``'s env
  (:mod:`uavoran.studies.sb3_arm`).

Metrics (Taylor & Stone's): the jumpstart (greedy success and gap at episode 0, every failed
episode charged its cost-to-go); episodes and training CPU seconds to a gap <= 50 %, 25 %,
15 % and to convergence (success >= 95 % each time, and gap <= 10 % for convergence), as
Kaplan-Meier medians with bootstrap CIs, a run that never got there censored at its budget,
never dropped; the area under the gap curve and its ratio to scratch's; the asymptote (the gap
on held-out episodes at the budget, and the share of evaluations after the first converged one
still converged); the lowest success of a run. Each arm against ``scratch``: per-seed paired
differences, an exact signed-rank test and Holm's adjustment over the table
(:mod:`uavoran.studies.paired`). Beside them, per city, the planner on the map given; and the
pre-training's CPU seconds against the median saving (the break-even number of cities). Every
run is a task (:mod:`uavoran.studies.runner`: on Ray, one CPU each); runs already written are
kept, so a study resumes.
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
from uavoran.agent.finetune import FineTuneConfig, finetune
from uavoran.agent.transfer import default_config, transfer_config
from uavoran.env.config import EnvConfig
from uavoran.env.presets import training_env_config
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel
from uavoran.model.generalist import MLP_NAME, RL_NAME, load_model_ref
from uavoran.model.generalist import NAME as GENERALIST
from uavoran.model.policy import GreedyPolicy
from uavoran.radio.map_error import REALISTIC_MAP_ERROR
from uavoran.studies.experiment import run_dir, train_or_keep, write_csv
from uavoran.studies.paired import compare, holm
from uavoran.studies.runner import RayRunner, Run, Runner, run_all
from uavoran.studies.sb3_arm import sb3_dqn_run
from uavoran.studies.survival import format_ci, format_km, kaplan_meier, km_median_ci, median_ci

CITIES = ("env1", "env2", "munich", "etoile")
ARMS = (
    "scratch",
    "base",
    "mlp-generalist",
    "planning",
    "planning-rl",
    "paper-scratch",
    "paper-base",
    "sb3-dqn",
)
FINE_TUNED = {"planning": GENERALIST, "planning-rl": RL_NAME}
"""The arms that fine-tune a shipped planning network by reward alone, and the network."""
PARENTS = {"base": "scratch", "paper-base": "paper-scratch"}
"""The arms that transfer from a model trained in ``base``, and the arm whose learner that is."""
SUCCESS = RunConfig.success_threshold
MILESTONES = {"gap50": 0.5, "gap25": 0.25, "gap15": 0.15, "converged": RunConfig.gap_threshold}
HELD_OUT_SEED = 777
"""Seed of the held-out episodes (the evaluation set's is 12345)."""
EVAL_EVERY_EPISODES = 48
"""Training episodes between two evaluations, in every arm (a multiple of the fine-tune's
batch)."""
DEFAULT_MAP_ERROR = REALISTIC_MAP_ERROR
"""The study's world unless the command line sets one: the map the UAV is given is wrong."""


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
    run |= {"eval_every_episodes": EVAL_EVERY_EPISODES}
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
    finished = run_dir(out, city, arm, seed)
    if (finished / "summary.json").is_file() and (finished / "heldout.json").is_file():
        return str(finished)  # its summaries are all the report reads (a committed study's)
    if arm in FINE_TUNED:
        path = run_dir(out, city, arm, seed)
        return fine_tune_run(path, city, seed, budget, quick, env, FINE_TUNED[arm])
    run = {"seed": seed, **run_settings(budget, quick)}
    if arm == "sb3-dqn":
        config = _learner("scratch", city, run, env)
        held_out_set = EvaluationSet(config.env, 20 if quick else 500, HELD_OUT_SEED)
        return sb3_dqn_run(run_dir(out, city, arm, seed), config, held_out_set)
    parent = train_parent(out, arm, seed, budget, quick, env) if arm in PARENTS else None
    if arm == "mlp-generalist":
        parent = load_model_ref(MLP_NAME)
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


def fine_tune_run(
    path: Path,
    city: str,
    seed: int,
    budget: int,
    quick: bool,
    env: Mapping[str, Any] | None = None,
    parent_ref: str = GENERALIST,
) -> str:
    """A fine-tuning arm's run: the reward-only fine-tune of the shipped planning network
    ``parent_ref`` (:mod:`uavoran.agent.finetune`), on the evaluation schedule every arm
    shares, scored on the held-out episodes; a run already in ``path`` is kept."""
    if not (path / "summary.json").is_file():
        run = run_settings(budget, quick)
        config = FineTuneConfig(
            episodes=budget,
            eval_every=run["eval_every_episodes"],
            eval_episodes=run.get("eval_episodes", TrainConfig().run.eval_episodes),
            seed=seed,
        )
        world = replace(training_env_config(city, observation="map"), **(env or {}))
        held_out = EvaluationSet(world, 20 if quick else 500, HELD_OUT_SEED)
        parent = load_model_ref(parent_ref)
        summary, _ = finetune(parent, world, config, held_out=held_out)
        path.mkdir(parents=True, exist_ok=True)
        (path / "heldout.json").write_text(strict_json(summary.pop("held_out")))
        (path / "summary.json").write_text(strict_json(summary))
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
                        done_files=("summary.json", "heldout.json"),  # what the report reads
                    )
                )
    return runs


# ----------------------------------------------------------------------------- statistics
def events(runs: list[dict[str, Any]], gap: float) -> dict[str, np.ndarray]:
    """Per run summary (a training run's or a fine-tune's: ``evaluations`` with ``episode``,
    ``train_cpu_s``, ``success_rate``, ``optimality_gap``; totals ``episodes`` and
    ``train_cpu_s``): the episodes and training CPU seconds to its first evaluation with
    success >= :data:`SUCCESS` and a gap <= ``gap``, or its totals where it never got there
    (censored); ``observed`` says which."""
    out: dict[str, list[Any]] = {"episodes": [], "cpu_s": [], "observed": []}
    for run in runs:
        first = next((e for e in run["evaluations"] if _within(e, gap)), None)
        at = first or run
        out["episodes"].append(at["episode" if first else "episodes"])
        out["cpu_s"].append(at["train_cpu_s"])
        out["observed"].append(first is not None)
    return {k: np.array(v, dtype=bool if k == "observed" else float) for k, v in out.items()}


def _within(evaluation: Mapping[str, Any], gap: float) -> bool:
    return evaluation["success_rate"] >= SUCCESS and evaluation["optimality_gap"] <= gap


def gap_curve(run: Mapping[str, Any]) -> np.ndarray:
    """A run's gap at each evaluation, 1 (capped) where success was under :data:`SUCCESS`."""
    return np.array(
        [
            min(e["optimality_gap"], 1.0) if e["success_rate"] >= SUCCESS else 1.0
            for e in run["evaluations"]
        ]
    )


def still_converged(run: Mapping[str, Any]) -> float | None:
    """The share of a run's evaluations after its first converged one that are converged too
    (None if it never converged or that was its last)."""
    flags = [_within(e, RunConfig.gap_threshold) for e in run["evaluations"]]
    if True not in flags:
        return None
    later = flags[flags.index(True) + 1 :]
    return float(np.mean(later)) if later else None


# ----------------------------------------------------------------------------- the report
def load_runs(out: Path, city: str, arm: str, seeds: int) -> list[dict[str, Any]]:
    """The summaries (with their held-out scores) of one city and arm, seeds in order."""
    runs = []
    for seed in range(seeds):
        path = run_dir(out, city, arm, seed)
        summary = json.loads((path / "summary.json").read_text())
        if (path / "heldout.json").is_file():
            summary["held_out"] = json.loads((path / "heldout.json").read_text())
        runs.append(summary)
    return runs


def study_rows(
    runs: Mapping[tuple[str, str], list[dict[str, Any]]], budget: int
) -> list[dict[str, Any]]:
    """One row per city and arm of ``runs`` (:func:`load_runs`, keyed by city and arm, in
    order; every city has ``scratch``): every metric, and each arm's paired comparison with
    ``scratch`` on episodes and CPU seconds to convergence, Holm-adjusted over the table.

    A time to a milestone ``m`` (``gap50``, ``gap25``, ``gap15``, ``converged``) in ``unit``
    (``episodes``, ``cpu_s``) is ``{m}_{unit}``, its Kaplan-Meier median (None: not reached),
    with ``{m}_{unit}_ci95`` (a None end: past the longest run) and ``{m}_{unit}_bound`` (the
    longest run, which an unreached median lies past); ``{m}_runs`` counts the runs that got
    there; ``paired_{unit}`` is the :class:`~uavoran.studies.paired.PairedComparison` as a
    dict."""
    rng = np.random.default_rng(0)
    ci_rng = np.random.default_rng(1)
    rows = []
    for (city, arm), arm_runs in runs.items():
        scratch_runs = runs[(city, "scratch")]
        seeds = len(arm_runs)
        row: dict[str, Any] = {"city": city, "arm": arm, "seeds": seeds, "budget": budget}
        first = [r["evaluations"][0] for r in arm_runs]
        for key in ("success_rate", "optimality_gap"):
            row[f"jumpstart_{key}"] = median_ci([e[key] for e in first], rng)
        for m, gap in MILESTONES.items():
            ev = events(arm_runs, gap)
            row[f"{m}_runs"] = int(ev["observed"].sum())
            for unit in ("episodes", "cpu_s"):
                median, low, high = km_median_ci(ev[unit], ev["observed"], ci_rng)
                row[f"{m}_{unit}"] = median
                row[f"{m}_{unit}_ci95"] = (low, high)
                row[f"{m}_{unit}_bound"] = float(ev[unit].max())
        if arm != "scratch":
            ev, ref = events(arm_runs, RunConfig.gap_threshold), events(scratch_runs, 0.10)
            for unit in ("episodes", "cpu_s"):
                row[f"paired_{unit}"] = compare(
                    (ev[unit], ev["observed"]), (ref[unit], ref["observed"])
                ).to_dict()
            ratios = [
                float(gap_curve(a).mean() / gap_curve(s).mean())
                for a, s in zip(arm_runs, scratch_runs, strict=True)
            ]
            row["area_ratio"] = median_ci(ratios, rng)
        row["gap_auc"] = median_ci([float(gap_curve(r).mean()) for r in arm_runs], rng)
        kept = [x for x in map(still_converged, arm_runs) if x is not None]
        row["still_converged"] = median_ci(kept, rng) if kept else (None, None, None)
        row["lowest_success_rate"] = min(
            min(e["success_rate"] for e in r["evaluations"]) for r in arm_runs
        )
        for key in ("success_rate", "optimality_gap"):
            row[f"held_out_{key}"] = median_ci([r["held_out"][key] for r in arm_runs], rng)
        rows.append(row)
    tests = [(r, u) for r in rows for u in ("episodes", "cpu_s") if f"paired_{u}" in r]
    for (r, u), p in zip(tests, holm([r[f"paired_{u}"]["p_value"] for r, u in tests]), strict=True):
        r[f"paired_{u}"]["p_holm"] = p
    return rows


def _km_cell(row: dict[str, Any], m: str, unit: str, digits: int) -> str:
    name = f"{m}_{unit}"
    return format_km(
        row[name], row[f"{name}_ci95"], row[f"{name}_bound"], row[f"{m}_runs"], row["seeds"], digits
    )


def _paired_cell(c: Mapping[str, Any], digits: int) -> str:
    ratio = "n/a" if c["median_ratio"] is None else f"{c['median_ratio']:.2f}"
    kind = "" if c["ratio_kind"] == "=" else f"{c['ratio_kind']} "
    counts = f"{c['both_reached']}/{c['reference_censored']}/{c['arm_censored']}/{c['neither']}"
    return (
        f"{c['median_difference']:+.{digits}f} (x {kind}{ratio}; {counts}) "
        f"p = {c['p_value']:.4f}, Holm {c['p_holm']:.4f}"
    )


def write_study_table(rows: list[dict[str, Any]], out: Path, meta: dict[str, Any]) -> None:
    """``table.md`` and ``table.csv``."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "table.csv")
    budget = rows[0]["budget"]
    km = "KM median [95 % CI] (n reached / N)"
    error = meta.get("map_error") or {}
    lines = [
        "# Transfer study: paired arms in held-out cities",
        "",
        f"{meta['seeds']} paired seeds per arm and city, a fixed budget of {budget} episodes"
        f" per run (no early stop), every arm evaluated every {meta['eval_every']} episodes on"
        " the same evaluation set of its city (200 episodes, seed 12345), against the planner"
        f" on the true map; map error {error.get('map_error_db', 0):g} dB at"
        f" {error.get('map_error_corr_m', 50):g} m (the map the UAV is given is not the one"
        " that produces outage)." + (" QUICK RUN: not for reporting." if meta["quick"] else ""),
        "A gap charges every failed episode its cost-to-go; converged: greedy success >= 95 %"
        " and a gap <= 10 %. Jumpstart, gap AUC, still converged and held-out scores: medians"
        " over the seeds, 95 % bootstrap CIs in brackets. Episodes and CPU seconds to a"
        " milestone: Kaplan-Meier (KM) medians over the seeds, a run that never got there"
        " censored at its budget, never dropped; `>= X`: fewer than half got there, so it lies"
        " past X, the longest run; `(n reached / N)` counts the runs that got there. CPU"
        " seconds: user + system of the training process, evaluations excluded, at machine"
        f" speed index {meta['speed_index']:.0f} updates/s (`uavoran.speed`).",
        "",
        "| city | arm | jumpstart success | jumpstart gap |"
        f" episodes to gap <= 25 %, {km} | episodes to gap <= 15 %, {km} |"
        f" episodes to convergence, {km} | CPU-s to convergence, {km} |"
        " gap AUC | still converged | lowest success | held-out gap at the budget |"
        " held-out success |",
        "|---" * 13 + "|",
    ]
    for r in rows:
        cells = [
            r["city"],
            r["arm"],
            format_ci(r["jumpstart_success_rate"]),
            format_ci(r["jumpstart_optimality_gap"]),
            _km_cell(r, "gap25", "episodes", 0),
            _km_cell(r, "gap15", "episodes", 0),
            _km_cell(r, "converged", "episodes", 0),
            _km_cell(r, "converged", "cpu_s", 1),
            format_ci(r["gap_auc"]),
            format_ci(r["still_converged"]),
            f"{r['lowest_success_rate']:.3f}",
            format_ci(r["held_out_optimality_gap"]),
            format_ci(r["held_out_success_rate"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Paired against `scratch`, seed by seed",
        "",
        "Per seed, `arm - scratch` in episodes and in CPU seconds to convergence; the median"
        " of those differences, then (`x`) the median of the per-seed ratios `arm / scratch`,"
        " and the pairs where both converged / only scratch did not / only the arm did not /"
        " neither did. A run that never converged counts at its budget (its totals): where"
        " only scratch did not, the difference is an upper bound (`<=` before the ratio: the"
        " saving is at least that); a pair where only the arm did not is ranked as the arm's"
        " largest loss; neither: a tie. p: the exact two-sided Wilcoxon signed-rank test of the"
        " differences; Holm: adjusted over every p of this table. The area ratio is the"
        " median per-seed ratio of the gap AUCs.",
        "",
        "| city | arm | episodes to convergence | CPU-s to convergence | area ratio |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        if r["arm"] == "scratch":
            continue
        cells = [
            r["city"],
            r["arm"],
            _paired_cell(r["paired_episodes"], 0),
            _paired_cell(r["paired_cpu_s"], 1),
            format_ci(r["area_ratio"], 2),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    if meta.get("planner_on_given_map"):
        lines += [
            "",
            "## The planner on the map given",
            "",
            "The exact planner on the map the UAV is given, flown through the true outage, on"
            " the same evaluation set: what a planner with only that map flies (a gap under"
            " it is what learning from the flights bought).",
            "",
            "| city | success | gap |",
            "|---|---|---|",
        ]
        for city, b in meta["planner_on_given_map"].items():
            gap = f"{b['optimality_gap']:.3f}".replace("-0.000", "0.000")  # rounding's sign
            lines.append(f"| {city} | {b['success_rate']:.3f} | {gap} |")
    if meta.get("break_even"):
        lines += ["", meta["break_even"]]
    (out / "table.md").write_text("\n".join(lines) + "\n")


def break_even(rows: list[dict[str, Any]], pretrain_cpu_s: float, arm: str) -> str | None:
    """How many new cities the pre-training's CPU seconds take to pay back, from the median
    over cities of the paired median saving of CPU seconds to convergence (None without the
    arm)."""
    savings = [-r["paired_cpu_s"]["median_difference"] for r in rows if r["arm"] == arm]
    if not savings:
        return None
    saving = float(np.median(savings))
    head = f"The `{arm}` arm's pre-training took {pretrain_cpu_s:.0f} CPU-s. "
    if saving <= 0:
        return head + f"It does not pay back: the median saving per city is {saving:.1f} CPU-s."
    kinds = {r["paired_cpu_s"]["ratio_kind"] for r in rows if r["arm"] == arm}
    if "~" in kinds:
        return head + (
            f"The median saving per new city is {saving:.1f} CPU-s to convergence (some runs"
            " of the arm did not converge, so it is no bound either way): it would pay for"
            f" itself after {int(np.ceil(pretrain_cpu_s / saving))} new cities."
        )
    bound = "<=" in kinds  # scratch censored somewhere: the saving is at least this
    return head + (
        f"The median saving per new city is {'at least ' if bound else ''}{saving:.1f} CPU-s"
        f" to convergence, so it pays for itself after {'at most ' if bound else ''}"
        f"{int(np.ceil(pretrain_cpu_s / saving))} new cities."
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
    ev = events(runs, RunConfig.gap_threshold)
    steps, survival = kaplan_meier(ev["episodes"], ev["observed"])
    budget = max(r["episodes"] for r in runs)
    x = np.concatenate([[0.0], np.repeat(steps, 2), [budget]])
    y = np.concatenate([[1.0, 1.0], np.repeat(survival, 2)])[: len(x)]
    ax.plot(x, y, label=f"{arm} ({int(ev['observed'].sum())}/{len(runs)})")
    ax.set_ylabel("share not yet converged")
    ax.set_ylim(-0.02, 1.02)


def _draw_gaps(ax: Any, arm: str, runs: list[dict[str, Any]]) -> None:
    curves = [gap_curve(r) for r in runs]
    n = min(len(c) for c in curves)
    episodes = [e["episode"] for e in runs[0]["evaluations"][:n]]
    stack = np.stack([c[:n] for c in curves])
    (line,) = ax.plot(episodes, np.median(stack, axis=0), label=arm)
    low, high = np.percentile(stack, [25, 75], axis=0)
    ax.fill_between(episodes, low, high, alpha=0.2, color=line.get_color())
    ax.set_ylabel("optimality gap (1 = under 95 % success)")
    ax.set_ylim(0.0, 1.02)


def given_map_baseline(
    city: str, env_settings: Mapping[str, Any], episodes: int
) -> dict[str, float]:
    """The planner on the map given in ``city`` on the study's evaluation set."""
    world = replace(training_env_config(city), **env_settings)
    baseline = EvaluationSet(world, episodes, TrainConfig().run.eval_seed).given_map_baseline()
    return {"success_rate": baseline.success_rate, "optimality_gap": baseline.optimality_gap}


def check_settings(
    out: Path, budget: int, quick: bool, env_settings: Mapping[str, Any], record: bool = True
) -> None:
    """Refuse (:class:`UserError`) a study whose budget or map error differs from those of the
    runs ``out`` already holds, which it would keep and report as its own; a new ``out``
    records them in ``settings.json`` when ``record`` (a folder with only a ``summary.json``
    is read from it)."""
    asked = {"budget": budget, "quick": quick, "map_error": dict(sorted(env_settings.items()))}
    recorded = out / "settings.json"
    if recorded.is_file():
        held = json.loads(recorded.read_text())
    elif (out / "summary.json").is_file():
        summary = json.loads((out / "summary.json").read_text())
        held = {"budget": summary["rows"][0]["budget"], "quick": summary["quick"]}
        held["map_error"] = dict(sorted(summary["map_error"].items()))
    else:
        if record:
            out.mkdir(parents=True, exist_ok=True)
            recorded.write_text(strict_json(asked))
        return
    if held != asked:
        raise UserError(
            f"{out} holds runs made with {_settings_words(held)}; this study asks"
            f" {_settings_words(asked)}: give another --out, or the same settings"
        )


def _settings_words(settings: Mapping[str, Any]) -> str:
    error = settings["map_error"]
    words = f"a budget of {settings['budget']} episodes"
    words += ", quick" if settings["quick"] else ""
    return words + (
        f", map error {error.get('map_error_db', 0):g} dB at"
        f" {error.get('map_error_corr_m', 50):g} m"
        + (f" (seed {error['map_error_seed']})" if "map_error_seed" in error else "")
    )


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
    report_only: bool = False,
) -> dict[str, Any]:
    """Every run, each a task of ``runner`` (default: Ray, on the cluster at ``address`` or
    ``RAY_ADDRESS``, else a local Ray with ``jobs`` CPUs; one CPU and one thread per run),
    then the table and plots from the runs' outputs in ``out_dir``. ``env_settings``:
    :class:`EnvConfig` fields every run flies with (the command line's map error; None:
    :data:`DEFAULT_MAP_ERROR`). ``report_only``: no run is trained; the report is built from
    the runs' summaries already in ``out_dir`` (:class:`UserError` naming one that is not)."""
    from uavoran.speed import speed_index

    if "scratch" not in arms:
        raise UserError("the study compares every arm with 'scratch': include it in --arms")
    unknown = sorted(set(arms) - set(ARMS))
    if unknown:
        raise UserError(f"unknown arms {unknown}; known: {', '.join(ARMS)}")
    if "base" in cities:
        raise UserError("'base' is where the parents train, not a held-out city: leave it out")
    batch = FineTuneConfig().batch
    if set(arms) & set(FINE_TUNED) and budget % batch:
        raise UserError(
            f"the planning arms fly {batch} episodes at a time: --max-episodes "
            f"must be a multiple of {batch}"
        )
    out = Path(out_dir)
    env_settings = DEFAULT_MAP_ERROR if env_settings is None else env_settings
    previous = out / "summary.json"
    check_settings(out, budget, quick, env_settings, record=not report_only)
    if report_only and previous.is_file():  # the machine that ran the runs, not this one
        index = json.loads(previous.read_text())["speed_index"]
    else:
        index = speed_index()
    work = study_runs(seeds, tuple(cities), tuple(arms), budget, quick, env_settings)
    if report_only:
        missing = [
            w.name
            for w in work
            if w.city != "base" and not (out / "runs" / w.name / "summary.json").is_file()
        ]
        if missing:
            raise UserError(
                f"--report-only: {out / 'runs'} has no run {missing[0]} (of {len(missing)} missing)"
            )
    else:
        run_all(out, work, runner or RayRunner(address, jobs), "experiment transfer", progress)
    runs = {(c, a): load_runs(out, c, a, seeds) for c in cities for a in arms}
    rows = study_rows(runs, budget)
    meta: dict[str, Any] = {
        "seeds": seeds,
        "quick": quick,
        "speed_index": index,
        "eval_every": 8 if quick else EVAL_EVERY_EPISODES,
        "map_error": dict(env_settings),
        "planner_on_given_map": {
            c: given_map_baseline(c, env_settings, 20 if quick else 200) for c in cities
        },
    }
    if "planning" in arms:
        model = load_model_ref(GENERALIST)
        meta["break_even"] = break_even(rows, float(model.metrics["train_cpu_s"]), "planning")
    write_study_table(rows, out, meta)
    plots = plot_study(runs, out)
    summary = meta | {
        "rows": rows,
        "files": {p.name: str(p) for p in [out / "table.md", out / "table.csv", *plots]},
    }
    (out / "summary.json").write_text(strict_json(summary))
    return summary
