"""The twin study (``uavoran experiment twin``): does a map fused from flights make each
next mission's plan better than the prediction it started as?

In each test city, at the study's map error (6 dB at 50 m; the error field of seed ``s`` is
the "world" of seed ``s``), ``missions`` missions fly in sequence from random launch points
to random targets (the env's areas). Each flies the planner's path on the map the twin gives
it, and measures as a UAV does (:func:`uavoran.radio.fusion.measure`: one Rayleigh fading
draw per position flown, the outage of that draw); its measurements join the measured layer,
and the map is fused again (:func:`uavoran.radio.fusion.fuse`, with the error model's
standard deviation and decorrelation distance) before the next mission. After each mission,
on a fixed evaluation set of the city (``eval_episodes`` episodes, their optima on the true
map), the planner on the fused map is scored against the oracle, as the transfer study
scores the planner on the map given; and the fused map's error: RMSE [dB] of its SINR
against the true SINR on the cells flown so far, and on the cells of the evaluation set's
optimal paths (a fixed set of cells, the same after every mission).

The arm with fusion off is the same sequence with the prediction as every mission's map:
its planner is the transfer study's "planner on the map given", scored on the same
evaluation set. The table pairs the two arms by seed (the same world, launch points and
evaluation set): the final gaps, their per-seed differences and an exact Wilcoxon signed-rank
test with Holm's correction over the cities.

The fine-tunes (the first ``finetune_seeds`` seeds of each city): before each mission, the
shipped planning generalist is fine-tuned by reward (:mod:`uavoran.agent.finetune`) on the
map that mission is given, the fused map, and, as the arm with fusion off, on the
prediction: the same parent, city, world, training seed and evaluation set, the map given
the only difference. Each stops at its first converged evaluation (every 24 episodes, on the
study's evaluation set: success >= 0.95 and a gap <= 0.10) or at ``finetune_episodes``; the
episodes it needed are its convergence episode, censored at the budget where it did not
converge. The table sets the median over the first 10 missions beside the median over the
last 10, per arm.
"""

from __future__ import annotations

import json
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.errors import UserError
from uavoran.jsonio import strict_json

EVAL_SEED = 777
"""Seed of every city's evaluation set (the same for every seed of the study)."""


@dataclass(frozen=True)
class TwinConfig:
    """One sequence of the study.

    Attributes:
        missions: missions flown in sequence.
        eval_episodes: episodes of the evaluation set scored after each mission.
        map_error_db, map_error_corr_m: the map error (the prior the fusion assumes too).
        finetune_seeds: the seeds (``0 .. finetune_seeds - 1``) whose sequences also fine-tune
            before every mission, in both arms.
        finetune_episodes: each fine-tune's budget [episodes].
    """

    missions: int = 30
    eval_episodes: int = 50
    map_error_db: float = 6.0
    map_error_corr_m: float = 50.0
    finetune_seeds: int = 5
    finetune_episodes: int = 480


FINETUNE_EVAL_EVERY = 24
"""Episodes between two evaluations of a fine-tune (its convergence is known to this)."""


def twin_world(city: str, seed: int, config: TwinConfig, **env: Any) -> Any:
    """The evaluation set of ``city`` in world ``seed`` at the study's map error (``env``:
    more env settings, an observation say): its core holds the prediction and the truth."""
    from uavoran.agent.evaluation import EvaluationSet
    from uavoran.env.presets import training_env_config

    world = replace(
        training_env_config(city, **env),
        map_error_db=config.map_error_db,
        map_error_corr_m=config.map_error_corr_m,
        map_error_seed=seed,
    )
    return EvaluationSet(world, config.eval_episodes, EVAL_SEED)


@dataclass(frozen=True)
class Flown:
    """One mission of a sequence: the map it was given, and what its flight made of it.

    Attributes:
        mission: its number, from 1.
        given: the map it planned on (the fused map of the missions before).
        fused: the map fused after it (:class:`uavoran.radio.fusion.FusedMap`).
        layer: the measured layer so far (every mission's samples, this one's included).
        fusion_cpu_s: the fusion's CPU time [s].
    """

    mission: int
    given: Any
    fused: Any
    layer: Any
    fusion_cpu_s: float


def flown_missions(evaluation: Any, city: str, seed: int, config: TwinConfig) -> Iterator[Flown]:
    """The study's ``missions`` in sequence in the world of ``evaluation`` (module
    docstring): each flies the planner's path on the map fused from the flights before,
    measures as a UAV does, and the map is fused again."""
    from uavoran.planner import Planner
    from uavoran.radio.fusion import RAYLEIGH_DB_MEAN, MeasuredLayer, fuse, measure, residuals_db

    env = evaluation.env_config
    prediction, truth = evaluation.core.given_maps[0], evaluation.core.true_maps[0]
    rng = np.random.default_rng([seed, zlib.crc32(city.encode())])
    layer = MeasuredLayer.empty(prediction.shape)
    current = prediction
    for mission in range(1, config.missions + 1):
        _city, starts, targets = evaluation.core.draw_episodes(rng, 1)
        plan = Planner(current, step_m=env.step_m, cost=env.cost).plan(
            starts[0], targets[0], env.reach_tolerance_m
        )
        cells = truth.to_cell(plan.path_xy_m)
        at = tuple(cells.T)
        measured, _in_outage = measure(truth.sinr_db[at], truth.outage[at], rng)
        layer.add(cells, residuals_db(measured, prediction.sinr_db[at], RAYLEIGH_DB_MEAN))
        t0 = time.process_time()
        fused = fuse(prediction, layer, config.map_error_db, config.map_error_corr_m)
        fusion_cpu_s = time.process_time() - t0
        yield Flown(mission, current, fused, layer, fusion_cpu_s)
        current = fused.radio_map


def twin_sequence(
    city: str, seed: int, config: TwinConfig, finetune: bool = False
) -> dict[str, Any]:
    """The study's sequence of ``missions`` in ``city`` for world ``seed`` (module
    docstring); its per-mission curves and final figures, and with ``finetune`` each
    mission's fine-tunes (``finetune_fused``, ``finetune_prediction``)."""
    from uavoran.model.generalist import NAME, load_model_ref
    from uavoran.speed import speed_index

    evaluation = twin_world(city, seed, config)
    env = evaluation.env_config
    prediction, truth = evaluation.core.given_maps[0], evaluation.core.true_maps[0]
    eval_cells = np.zeros(prediction.shape, dtype=bool)
    for path in evaluation.optimal_paths:
        eval_cells[tuple(truth.to_cell(path).T)] = True
    given = evaluation.given_map_baseline()
    parent = load_model_ref(NAME) if finetune else None
    rows: list[dict[str, Any]] = []
    for flown_mission in flown_missions(evaluation, city, seed, config):
        mission, fused, layer = flown_mission.mission, flown_mission.fused, flown_mission.layer
        tunes: dict[str, Any] = {}
        if parent is not None:
            for arm, maps in (("fused", [flown_mission.given]), ("prediction", None)):
                tunes[f"finetune_{arm}"] = _finetune(
                    parent, env, maps, seed * 1000 + mission, config
                )
        current = fused.radio_map
        scored = evaluation.planner_on([current])
        flown = layer.count > 0
        rows.append(
            {
                "mission": mission,
                "optimality_gap": scored.optimality_gap,
                "success_rate": scored.success_rate,
                "rmse_flown_db": _rmse(current, truth, flown),
                "rmse_flown_prediction_db": _rmse(prediction, truth, flown),
                "rmse_eval_cells_db": _rmse(current, truth, eval_cells),
                "samples": layer.samples,
                "cells_observed": fused.cells_observed,
                "fusion_cpu_s": flown_mission.fusion_cpu_s,
                **tunes,
            }
        )
    return {
        "city": city,
        "seed": seed,
        "speed_index": speed_index(),
        "config": config.__dict__,
        "grid": list(prediction.shape),
        "prediction": {
            "optimality_gap": given.optimality_gap,
            "success_rate": given.success_rate,
            "rmse_eval_cells_db": _rmse(prediction, truth, eval_cells),
        },
        "fused": rows[-1],
        "missions": rows,
    }


def _finetune(
    parent: Any, env: Any, maps: list[Any] | None, seed: int, config: TwinConfig
) -> dict[str, Any]:
    """One fine-tune of ``parent`` before a mission (module docstring), given ``maps`` (None:
    the prediction); what it needed and reached."""
    from uavoran.agent.finetune import FineTuneConfig
    from uavoran.agent.finetune import finetune as run

    tune = FineTuneConfig(
        episodes=config.finetune_episodes,
        eval_every=FINETUNE_EVAL_EVERY,
        eval_episodes=config.eval_episodes,
        eval_seed=EVAL_SEED,
        seed=seed,
        stop_on_convergence=True,
    )
    summary, _ = run(parent, replace(env, observation="map"), tune, given_maps=maps)
    return {
        "episodes_needed": summary["convergence_episode"],
        "episodes": summary["episodes"],
        "env_steps": summary["env_steps"],
        "train_cpu_s": summary["train_cpu_s"],
        "initial_optimality_gap": summary["initial_optimality_gap"],
        "final_optimality_gap": summary["final_optimality_gap"],
        "final_success_rate": summary["final_success_rate"],
    }


def _rmse(radio_map: Any, truth: Any, cells: np.ndarray) -> float:
    diff = radio_map.sinr_db.astype(np.float64) - truth.sinr_db.astype(np.float64)
    return float(np.sqrt(np.mean(diff[cells] ** 2)))


def twin_run(out_dir: str, city: str, seed: int, config: dict[str, Any]) -> None:
    """A study task: the sequence of ``city`` and ``seed`` into ``runs/{city}-twin-seed{seed}``
    of the study ``out_dir``: ``summary.json``, and ``finetunes.json`` (every mission's
    fine-tunes) for a seed below ``finetune_seeds``."""
    twin = TwinConfig(**config)
    result = twin_sequence(city, seed, twin, finetune=seed < twin.finetune_seeds)
    folder = Path(out_dir) / "runs" / f"{city}-twin-seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    keys = ("finetune_fused", "finetune_prediction")
    if seed < twin.finetune_seeds:
        tunes = [
            {"mission": m["mission"], **{k: m.pop(k) for k in keys}} for m in result["missions"]
        ]
        (folder / "finetunes.json").write_text(
            strict_json({"speed_index": result["speed_index"], "missions": tunes}, indent=2)
        )
    (folder / "summary.json").write_text(strict_json(result, indent=2))


def run_twin_study(
    seeds: int,
    out_dir: str | Path,
    cities: tuple[str, ...],
    config: TwinConfig,
    *,
    jobs: int = 1,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Every (city, seed) sequence as a task (:mod:`uavoran.studies.runner`), then the table,
    curves and summary in ``out_dir``; the summary."""
    from uavoran.studies.runner import RayRunner, Run, run_all

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = out / "settings.json"
    if settings.is_file() and json.loads(settings.read_text()) != config.__dict__:
        raise UserError(
            f"{out} holds a twin study of other settings ({settings.read_text().strip()}); "
            f"this one asks {json.dumps(config.__dict__)}: choose another --out"
        )
    settings.write_text(strict_json(config.__dict__, indent=2))
    runs = [
        Run(
            name=f"{city}-twin-seed{seed}",
            seed=seed,
            city=city,
            call=twin_run,
            args=(city, seed, config.__dict__),
            done_files=("summary.json", "finetunes.json")
            if seed < config.finetune_seeds
            else ("summary.json",),
        )
        for city in cities
        for seed in range(seeds)
    ]
    run_all(out, runs, RayRunner(address, jobs), "experiment twin", progress)
    sequences = {
        city: [
            json.loads((out / "runs" / f"{city}-twin-seed{s}" / "summary.json").read_text())
            for s in range(seeds)
        ]
        for city in cities
    }
    tunes = {
        city: [
            json.loads((out / "runs" / f"{city}-twin-seed{s}" / "finetunes.json").read_text())
            for s in range(min(seeds, config.finetune_seeds))
        ]
        for city in cities
    }
    return write_twin_report(out, sequences, config, tunes)


def write_twin_report(
    out: Path,
    sequences: dict[str, list[dict[str, Any]]],
    config: TwinConfig,
    tunes: dict[str, list[dict[str, Any]]] | None = None,
) -> dict[str, Any]:
    """``table.md``, ``curves.png`` and ``summary.json`` of the sequences and of their
    fine-tunes (``tunes``: per city, each fine-tuned seed's ``finetunes.json``)."""
    from uavoran.studies.paired import holm, signed_rank_p

    tunes = {city: runs for city, runs in (tunes or {}).items() if runs}

    rows: list[dict[str, Any]] = []
    for city, runs in sequences.items():
        fused = np.array([r["fused"]["optimality_gap"] for r in runs])
        given = np.array([r["prediction"]["optimality_gap"] for r in runs])
        rows.append(
            {
                "city": city,
                "seeds": len(runs),
                "gap_prediction_median": float(np.median(given)),
                "gap_fused_median": float(np.median(fused)),
                "ratio_median": float(np.median(fused / given)),
                "half_or_less_in": int(np.sum(fused <= 0.5 * given)),
                "difference_median": float(np.median(fused - given)),
                "p": signed_rank_p(fused - given),
                "rmse_eval_prediction_db": float(
                    np.median([r["prediction"]["rmse_eval_cells_db"] for r in runs])
                ),
                "rmse_eval_fused_db": float(
                    np.median([r["fused"]["rmse_eval_cells_db"] for r in runs])
                ),
                "rmse_flown_rises": _rises(
                    np.median([[m["rmse_flown_db"] for m in r["missions"]] for r in runs], axis=0)
                ),
                "fusion_cpu_s_max": float(
                    max(m["fusion_cpu_s"] for r in runs for m in r["missions"])
                ),
            }
        )
    for row, adjusted in zip(rows, holm([float(r["p"]) for r in rows]), strict=True):
        row["p_holm"] = adjusted
    tune_rows = [_tune_row(city, runs, config) for city, runs in tunes.items()]
    for row, adjusted in zip(tune_rows, holm([float(r["p"]) for r in tune_rows]), strict=True):
        row["p_holm"] = adjusted
    summary = {"config": config.__dict__, "rows": rows, "finetune_rows": tune_rows}
    (out / "summary.json").write_text(strict_json(summary, indent=2))
    (out / "table.md").write_text(_table(rows, config) + _tune_table(tune_rows, config))
    _curves(out / "curves.png", sequences, tunes)
    return summary


WINDOW = 10
"""Missions at each end of a sequence whose fine-tunes the table compares."""


def needed(tune: dict[str, Any]) -> float:
    """The episodes a fine-tune needed; ``inf`` where it did not converge (censored)."""
    episodes = tune["episodes_needed"]
    return float("inf") if episodes is None else float(episodes)


def _tune_row(city: str, runs: list[dict[str, Any]], config: TwinConfig) -> dict[str, Any]:
    """The fine-tunes of a city: medians of the episodes needed over the first and the last
    :data:`WINDOW` missions of every seed, per arm; the per-seed differences of the last
    missions' medians (fused minus prediction; a censored fine-tune counted at the budget,
    which can only shrink a difference in the fused map's favour) and their signed-rank p."""
    from uavoran.studies.paired import signed_rank_p

    row: dict[str, Any] = {"city": city, "seeds": len(runs)}
    window = min(WINDOW, len(runs[0]["missions"]))
    last_median: dict[str, np.ndarray] = {}
    for arm in ("fused", "prediction"):
        grid = np.array([[needed(m[f"finetune_{arm}"]) for m in r["missions"]] for r in runs])
        first, last = float(np.median(grid[:, :window])), float(np.median(grid[:, -window:]))
        row[f"{arm}_first_median"], row[f"{arm}_last_median"] = first, last
        row[f"{arm}_censored"] = int(np.isinf(grid).sum())
        row[f"{arm}_runs"] = int(grid.size)
        row[f"{arm}_train_cpu_s"] = float(
            sum(m[f"finetune_{arm}"]["train_cpu_s"] for r in runs for m in r["missions"])
        )
        capped = np.minimum(grid, config.finetune_episodes)
        last_median[arm] = np.median(capped[:, -window:], axis=1)
    first, last = row["fused_first_median"], row["fused_last_median"]
    row["target_met"] = bool(last <= 0.5 * first)
    row["difference_last_median"] = float(
        np.median(last_median["fused"] - last_median["prediction"])
    )
    row["p"] = signed_rank_p(last_median["fused"] - last_median["prediction"])
    row["speed_index"] = [r["speed_index"] for r in runs]
    return row


def _episodes(value: float, budget: int) -> str:
    return f"> {budget}" if np.isinf(value) else f"{value:g}"


def _tune_table(rows: list[dict[str, Any]], config: TwinConfig) -> str:
    if not rows:
        return ""
    b = config.finetune_episodes
    head = (
        f"\nFine-tunes of the planning generalist before each mission, on the map the mission "
        f"is given (fused) or on the prediction (fusion off): episodes needed to converge "
        f"(evaluated every {FINETUNE_EVAL_EVERY}, budget {b}; not converged: censored, "
        f"> {b}), medians over the first and the last {WINDOW} missions of every seed; the "
        "per-seed difference of the last missions' medians, exact Wilcoxon signed-rank, Holm "
        "over the cities.\n\n"
        "| city | seeds | fused: first / last | last <= half of first | prediction: first / "
        "last | censored, fused / prediction | median difference, last | p (Holm) | training "
        "CPU s, fused / prediction |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    lines = [
        f"| {r['city']} | {r['seeds']} | {_episodes(r['fused_first_median'], b)} / "
        f"{_episodes(r['fused_last_median'], b)} | {'yes' if r['target_met'] else 'no'} | "
        f"{_episodes(r['prediction_first_median'], b)} / "
        f"{_episodes(r['prediction_last_median'], b)} | {r['fused_censored']} / "
        f"{r['prediction_censored']} of {r['fused_runs']} | {r['difference_last_median']:+g} | "
        f"{r['p']:.4f} ({r['p_holm']:.4f}) | {r['fused_train_cpu_s']:.0f} / "
        f"{r['prediction_train_cpu_s']:.0f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def _rises(curve: np.ndarray) -> int:
    """Missions after which the curve (the median over seeds) rose."""
    return int(np.sum(np.diff(curve) > 0))


def _table(rows: list[dict[str, Any]], config: TwinConfig) -> str:
    head = (
        f"Twin study: {config.missions} missions in sequence, map error "
        f"{config.map_error_db:g} dB at {config.map_error_corr_m:g} m, planner gaps on a "
        f"{config.eval_episodes}-episode evaluation set after the last mission (medians over "
        "seeds); paired by seed, exact Wilcoxon signed-rank, Holm over the cities.\n\n"
        "| city | seeds | gap, prediction | gap, fused | fused / prediction | seeds at <= half | "
        "median difference | p (Holm) | RMSE on the evaluation paths' cells, prediction / "
        "fused [dB] | fusion CPU max [s] |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    lines = [
        f"| {r['city']} | {r['seeds']} | {r['gap_prediction_median']:.3f} | "
        f"{r['gap_fused_median']:.3f} | {r['ratio_median']:.2f} | "
        f"{r['half_or_less_in']} of {r['seeds']} | {r['difference_median']:+.3f} | "
        f"{r['p']:.4f} ({r['p_holm']:.4f}) | {r['rmse_eval_prediction_db']:.2f} / "
        f"{r['rmse_eval_fused_db']:.2f} | {r['fusion_cpu_s_max']:.2f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def _curves(
    path: Path, sequences: dict[str, list[dict[str, Any]]], tunes: dict[str, list[dict[str, Any]]]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4 if tunes else 3, figsize=(22 if tunes else 17, 4.5))
    for city, runs in sequences.items():
        missions = [m["mission"] for m in runs[0]["missions"]]
        gap = np.median([[m["optimality_gap"] for m in r["missions"]] for r in runs], axis=0)
        rmse = np.median([[m["rmse_eval_cells_db"] for m in r["missions"]] for r in runs], axis=0)
        start = np.median([r["prediction"]["optimality_gap"] for r in runs])
        line = axes[0].plot([0, *missions], [start, *gap])
        axes[0].axhline(start, color=line[0].get_color(), linestyle=":")
        prior = np.median([r["prediction"]["rmse_eval_cells_db"] for r in runs])
        axes[1].plot([0, *missions], [prior, *rmse], label=city, color=line[0].get_color())
        for key, style in (("rmse_flown_db", "-"), ("rmse_flown_prediction_db", ":")):
            flown = np.median([[m[key] for m in r["missions"]] for r in runs], axis=0)
            axes[2].plot(missions, flown, style, color=line[0].get_color())
    axes[0].set(xlabel="missions flown", ylabel="planner's optimality gap (median over seeds)")
    axes[0].set_title("fused map (solid) vs prediction (dotted)")
    axes[1].set(xlabel="missions flown", ylabel="RMSE of the map's SINR [dB]")
    axes[1].set_title("on the evaluation paths' cells")
    axes[1].legend()
    axes[2].set(xlabel="missions flown", ylabel="RMSE of the map's SINR [dB]")
    axes[2].set_title("on the cells flown so far: fused (solid), prediction (dotted)")
    for runs in tunes.values():
        missions = [m["mission"] for m in runs[0]["missions"]]
        color = None
        for arm, style in (("fused", "-"), ("prediction", ":")):
            grid = [[needed(m[f"finetune_{arm}"]) for m in r["missions"]] for r in runs]
            curve = np.median(np.array(grid), axis=0)
            line = axes[3].plot(
                missions, np.where(np.isinf(curve), np.nan, curve), style, color=color
            )
            color = line[0].get_color()
    if tunes:
        axes[3].set(xlabel="mission", ylabel="episodes the fine-tune needed (median over seeds)")
        axes[3].set_title("fine-tune on the fused map (solid), on the prediction (dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
