"""Library commands: ``uavoran radiomap|scenarios|plan|demand|train|transfer|experiment``.

The console script ``uavoran`` is :func:`services.cli.main`, which adds the system commands
to the parser built here. Every command prints JSON with ``--json``; user mistakes exit with
status 2 and a one-line ``error: ...`` on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import sys
import typing
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.argtypes import at_least, image_path, real
from uavoran.errors import UserError
from uavoran.jsonio import strict_json

Handler = Callable[[argparse.Namespace], int]


def parse_xy(text: str) -> tuple[float, float]:
    """``"X,Y"`` [m] -> ``(x, y)``."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    return x, y


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    print(strict_json(payload, indent=2) if getattr(args, "json", False) else text)


def _load_map_or_scenario(ref: str):
    """A radio map from a ``.npz`` path or a scenario name, with the scenario if it is one."""
    from uavoran.env.scenarios import SCENARIOS, get_scenario
    from uavoran.radio.radiomap import RadioMap

    if (
        ref not in SCENARIOS
        and not ref.lower().endswith(".toml")  # a scenario file
        and (ref.endswith(".npz") or Path(ref).exists())
    ):
        return RadioMap.load(ref), None
    scenario = get_scenario(ref)  # a UserError listing the known scenarios if unknown
    return scenario.radio_map(), scenario


def _check_free(radio_map, xy: tuple[float, float], what: str) -> None:
    point = np.asarray(xy, dtype=float)
    if not radio_map.contains(point):
        x0, x1, y0, y1 = radio_map.extent_m
        raise UserError(
            f"{what} ({xy[0]:g}, {xy[1]:g}) m is outside the map "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m"
        )
    iy, ix = radio_map.to_cell(point)
    if radio_map.nofly[iy, ix]:
        raise UserError(f"{what} ({xy[0]:g}, {xy[1]:g}) m is inside a no-fly cell (building)")


MAP_ERROR_FIELDS = ("map_error_db", "map_error_corr_m", "map_error_seed")
"""The env settings of the map error (:class:`~uavoran.env.config.EnvConfig`), one option
each on every command that takes a scenario."""


def add_map_error_options(parser: argparse.ArgumentParser) -> None:
    """``--map-error-db S``, ``--map-error-corr-m D`` and ``--map-error-seed N``: the error
    between the radio map the UAV is given (the scenario's) and the true map that produces
    outage (:mod:`uavoran.radio.map_error`); unset, the scenario's own (a scenario file's
    ``[map_error]`` table), else none."""
    group = parser.add_argument_group(
        "map error (the scenario's radio map is the map the UAV is given; the true map, which "
        "produces outage, is it plus a correlated log-normal SINR error)"
    )
    group.add_argument(
        "--map-error-db",
        type=real(0.0),
        metavar="S",
        help="standard deviation of the SINR error [dB] (default: the scenario file's "
        "[map_error] db, else 0: the true map is the given one; experiment transfer, "
        "experiment twin and demo: 6)",
    )
    group.add_argument(
        "--map-error-corr-m",
        type=real(above=0.0),
        metavar="D",
        help="decorrelation distance of the error, autocorrelation exp(-d/D) [m] (default: "
        "the scenario file's, else 50)",
    )
    group.add_argument(
        "--map-error-seed",
        type=at_least(0),
        metavar="N",
        help="which error field, the same true map for every run of a seed (default: the "
        "scenario file's, else 0)",
    )


def map_error_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The map-error env settings the command line gives (:data:`MAP_ERROR_FIELDS`)."""
    return {n: getattr(args, n) for n in MAP_ERROR_FIELDS if getattr(args, n, None) is not None}


def _with_map_error(env, args: argparse.Namespace):
    """The env config ``env`` with the command line's map-error settings."""
    settings = map_error_settings(args)
    return replace(env, **settings) if settings else env


def _true_map_of(radio_map, scenario, args: argparse.Namespace):
    """The true map of the command line's map error on ``radio_map`` (of ``scenario``, None
    for a plain ``.npz`` map), and the error; ``radio_map`` itself without an error."""
    from uavoran.radio.map_error import MapError, true_map

    settings = map_error_settings(args)
    own = scenario.map_error if scenario is not None and scenario.map_error else MapError()
    error = MapError(
        db=settings.get("map_error_db", own.db),
        corr_m=settings.get("map_error_corr_m", own.corr_m),
        seed=settings.get("map_error_seed", own.seed),
    )
    return true_map(radio_map, error), error


# ---------------------------------------------------------------------------- radiomap
def cmd_generate(args: argparse.Namespace) -> int:
    from uavoran.env.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    radio_map, error = _true_map_of(scenario.radio_map(), scenario, args)
    path = radio_map.save(args.out)
    stats = radio_map.stats() | {"path": str(path)}
    if error.active:
        stats["map_error"] = error.to_dict()
    _emit(
        args,
        stats,
        f"wrote {path}: {stats['shape'][0]} x {stats['shape'][1]} cells, "
        f"coverage {stats['coverage_fraction']:.3f}, mean outage {stats['mean_outage']:.3f}",
    )
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from uavoran.plots import plot_radiomap

    radio_map, scenario = _load_map_or_scenario(args.map)
    radio_map, _ = _true_map_of(radio_map, scenario, args)
    areas = scenario.areas() if scenario is not None else {}
    trajectories = {}
    if args.trajectory:
        trajectories["trajectory"] = _read_path(Path(args.trajectory))
        _check_on_map(trajectories["trajectory"], radio_map, args.trajectory)
    out = plot_radiomap(radio_map, args.out, areas=areas, trajectories=trajectories)
    _emit(args, {"path": str(out)}, f"wrote {out}")
    return 0


def _read_path(path: Path) -> np.ndarray:
    """A trajectory from JSON: a list of [x, y], or an object with a "path" list (plan output)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:  # (a NUL in the name is a ValueError; so is bad JSON)
        raise UserError(f"cannot read trajectory {path}: {exc}") from None
    points = data.get("path") if isinstance(data, dict) else data
    try:
        arr = np.asarray(points, dtype=float) if points is not None else np.zeros((0,))
    except (TypeError, ValueError):  # ragged, or not numbers
        arr = np.zeros((0,))
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) == 0 or not np.isfinite(arr).all():
        raise UserError(f"{path}: a trajectory is a non-empty list of finite [x_m, y_m] pairs")
    return arr


def _check_on_map(path: np.ndarray, radio_map, source: str) -> None:
    """A trajectory off the map is refused (it would only shrink the map in the plot)."""
    outside = ~radio_map.contains(path)
    if outside.any():
        x, y = path[outside.argmax()]
        raise UserError(
            f"{source}: point ({x:g}, {y:g}) m of the trajectory is outside the map "
            f"{radio_map.name!r}; {int(outside.sum())} of {len(path)} points are"
        )


def cmd_raytrace(args: argparse.Namespace) -> int:
    from uavoran.radio.raytrace import raytrace_command

    radio_map = raytrace_command(
        args.scene,
        Path(args.out) if args.out else None,
        cell_size_m=args.cell_size_m,
        altitude_m=args.altitude_m,
        samples_per_tx=args.samples_per_tx,
        max_depth=args.max_depth,
    )
    stats = radio_map.stats()
    _emit(
        args,
        stats,
        f"ray-traced {args.scene}: {stats['shape']} cells, mean outage {stats['mean_outage']:.3f}",
    )
    return 0


def cmd_import_p2m(args: argparse.Namespace) -> int:
    from uavoran.radio.p2m import import_p2m_command

    if args.sir and args.noise_dbm is not None:
        raise UserError("give --noise-dbm (SINR over that floor) or --sir (no noise), not both")
    radio_map = import_p2m_command(
        args.files,
        args.out,
        kind=args.kind,
        noise_dbm="none" if args.sir else (-95.0 if args.noise_dbm is None else args.noise_dbm),
        threshold_db=args.threshold_db,
        area_m=args.area_m,
        cell_size_m=args.cell_size_m,
        altitude_m=args.altitude_m,
        name=args.name,
    )
    filled = radio_map.meta["gaps_filled"]
    stats = radio_map.stats() | {"path": args.out, "gaps_filled": filled}
    _emit(
        args,
        stats,
        f"wrote {args.out}: {stats['shape']} cells, mean outage {stats['mean_outage']:.3f}; "
        f"{filled['missing_receivers']} missing and {filled['unreached_receivers']} unreached "
        f"receivers filled ({filled['method']})",
    )
    return 0


# ---------------------------------------------------------------------------- scenarios
def cmd_scenarios(args: argparse.Namespace) -> int:
    from uavoran.env.scenarios import SCENARIOS

    rows = [s.to_dict() for s in SCENARIOS.values()]
    text = "\n".join(
        f"{r['name']:<14} {r['source']:<10} {r['size_m'][0]:.0f} x "
        f"{r['size_m'][1]:.0f} m  {r['description']}"
        for r in rows
    )
    _emit(args, {"scenarios": rows}, text)
    return 0


# ---------------------------------------------------------------------------- plan
def cmd_plan(args: argparse.Namespace) -> int:
    from uavoran.cost import TrajectoryCost
    from uavoran.env.scenarios import get_scenario
    from uavoran.planner import Planner, plan_command

    scenario = get_scenario(args.scenario)
    radio_map = scenario.radio_map()
    truth, error = _true_map_of(radio_map, scenario, args)
    _check_free(radio_map, args.start, "start")
    _check_free(radio_map, args.target, "target")
    cost = TrajectoryCost(args.step_weight, args.outage_weight)
    result = plan_command(
        radio_map,
        args.start,
        args.target,
        tolerance_m=args.tolerance_m,
        step_m=args.step_m,
        cost=cost,
    )
    trajectories = {"optimal plan": np.array(result["path"])}
    note = ""
    if error.active:
        # the plan on the given map, flown on the true one, against the oracle there
        path = np.array(result["path"])
        outage = truth.outage_at(path[1:]).astype(np.float64)
        oracle = Planner(truth, step_m=args.step_m, cost=cost).plan(
            args.start, args.target, args.tolerance_m
        )
        flown = cost.of(outage) if result["reached"] else None
        result["map_error"] = error.to_dict()
        result["true_map"] = {
            "cost": flown,
            "outage_events": float(outage.sum()),
            "optimal_cost": oracle.cost if oracle.reached else None,
            "optimality_gap": flown / oracle.cost - 1.0
            if oracle.reached and flown is not None
            else None,
            "optimal_path": [[float(x), float(y)] for x, y in oracle.path_xy_m],
        }
        trajectories = {"plan on the given map": path, "oracle (true map)": oracle.path_xy_m}
        if flown is not None and oracle.reached:
            note = (
                f"; on the true map ({error.db:g} dB error): cost {flown:.2f}, the oracle's "
                f"{oracle.cost:.2f}"
            )
    if args.plot:
        from uavoran.plots import plot_radiomap

        plot_radiomap(
            truth,
            args.plot,
            areas=scenario.areas(),
            trajectories=trajectories,
            points={"start": args.start, "target": args.target},
        )
    if result["reached"]:
        text = (
            f"reached: {result['steps']} steps, {result['outage_events']:.2f} expected outage "
            f"events, cost {result['cost']:.2f}{note}"
        )
    else:
        text = (
            f"UNREACHABLE: no path from {tuple(args.start)} m to within {args.tolerance_m:g} m "
            f"of {tuple(args.target)} m on the {args.step_m:g}-m lattice (the target is shut "
            "in by no-fly cells, or the tolerance is below the lattice's reach)"
        )
    _emit(args, result, text)
    return 0


# ---------------------------------------------------------------------------- demand
def cmd_demand(args: argparse.Namespace) -> int:
    from uavoran.demand import identify_target
    from uavoran.env.scenarios import get_scenario
    from uavoran.link import DemandConfig

    scenario = get_scenario(args.scenario)
    radio_map = scenario.radio_map()
    users = _read_users(Path(args.users))
    inside = radio_map.contains(users)
    if not inside.all():
        bad = users[~inside][0]
        raise UserError(
            f"{(~inside).sum()} user(s) outside the {scenario.name!r} area, "
            f"e.g. ({bad[0]:g}, {bad[1]:g}) m"
        )
    xs, ys = radio_map.cell_centers_m()
    gx, gy = np.meshgrid(xs, ys)
    area = scenario.target_area if args.within == "target-area" else None
    free = ~radio_map.nofly
    if area is not None:
        free &= area.contains(np.stack([gx, gy], -1))
    candidates = np.stack([gx[free], gy[free]], axis=1)
    config = DemandConfig(sinr_threshold_db=args.sinr_threshold_db)
    result = identify_target(users, candidates, radio_map.altitude_m, config).to_dict()
    t = result["target"]
    _emit(
        args,
        result,
        f"target ({t['x_m']:.0f}, {t['y_m']:.0f}, {t['altitude_m']:.0f}) m "
        f"serves {result['served_users']}/{len(users)} users",
    )
    return 0


def _read_users(path: Path) -> np.ndarray:
    """Users from JSON: ``[[x, y], ...]``, ``[{"x_m":..,"y_m":..}, ...]`` or ``{"users": ...}``."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(f"cannot read users file {path}: {exc}") from None
    if isinstance(data, dict):
        data = data.get("users")
    try:
        rows = [(u["x_m"], u["y_m"]) if isinstance(u, dict) else tuple(u) for u in data]
        users = np.asarray(rows, dtype=float)
    except (TypeError, KeyError, ValueError):
        raise UserError(f"{path}: users must be [[x_m, y_m], ...] or [{{x_m, y_m}}, ...]") from None
    if users.ndim != 2 or users.shape[1] != 2 or len(users) == 0 or not np.isfinite(users).all():
        raise UserError(f"{path}: users must be a non-empty list of finite (x_m, y_m) pairs")
    return users


# ---------------------------------------------------------------------------- learning
def _scenario_ref(ref: str) -> str:
    """A scenario reference as configs keep it: a name as given, a scenario file (``.toml``)
    as its absolute path, so that a saved model finds its city again from any folder."""
    return str(Path(ref).expanduser().resolve()) if ref.lower().endswith(".toml") else ref


CONFIG_ALIASES = {
    "stop_on_convergence": ("--no-stop", "go on after convergence"),
    "straight_prior": (
        "--no-prior",
        "learn without the straight-flight prior: the network starts from nothing, as the "
        "paper's does (a transfer needs its parent to be trained the same way)",
    ),
}
"""Boolean config fields with an older option of their own, which sets them false."""
ALWAYS_SET = ("seed", "straight_prior")
"""Config fields a learning command always sets, to their default unless given: a transfer
from a parent trained without the prior is refused unless ``--no-prior`` says so too."""


def config_fields() -> list[tuple[str, Any]]:
    """The fields of :class:`~uavoran.agent.config.TrainConfig`'s parts (run, dqn, network)
    that the training commands expose one option each, with their types."""
    from uavoran.agent.config import PARTS, TrainConfig

    hints = typing.get_type_hints(TrainConfig)
    return [
        (f.name, typing.get_type_hints(hints[part])[f.name])
        for part in PARTS
        for f in dataclasses.fields(hints[part])
    ]


POSITIVE_FIELDS = {
    "num_envs", "max_episodes", "n_step", "batch_size", "buffer_size", "eval_every_episodes",
    "eval_episodes", "torch_threads", "grid_features", "explore_hold_steps", "hidden",
    "grid_levels", "lr", "gamma", "target_tau", "grad_clip", "reward_scale",
}  # fmt: skip
"""TrainConfig fields that must be > 0 (every other number must be >= 0)."""
FRACTION_FIELDS = {
    "gamma", "target_tau", "eps_start", "eps_end", "warm_eps_start", "success_threshold",
    "keep_best_success",
}  # fmt: skip
"""TrainConfig fields that are at most 1."""


def field_type(name: str, hint: type) -> Any:
    """The argparse type of a TrainConfig number (or of a tuple's items): checked as it is
    parsed (:data:`POSITIVE_FIELDS`, :data:`FRACTION_FIELDS`)."""
    if hint is int:
        return at_least(1 if name in POSITIVE_FIELDS else 0)
    return real(
        0.0,
        above=0.0 if name in POSITIVE_FIELDS else None,
        at_most=1.0 if name in FRACTION_FIELDS else None,
    )


def check_out_dir(out: str, overwrite: bool) -> Path:
    """``--out`` checked before any training: a folder (not a file) that can be created and
    written, and not an earlier run's unless ``overwrite``; :class:`UserError` otherwise."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out {out}: is a file, not a folder")
    earlier = [name for name in ("summary.json", "model.safetensors") if (path / name).exists()]
    if earlier and not overwrite:
        raise UserError(f"--out {out}: holds a run already (give --overwrite to replace it)")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise UserError(f"--out {out}: {existing} is not a writable folder")
    return path


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One ``--field-name`` option per :func:`config_fields` field (help: the field's line in
    :class:`~uavoran.agent.config.TrainConfig`'s docstring, and its default; unset options
    leave the field to the defaults, or to a transfer's parent), and ``--set PATH=JSON`` for
    the env's nested settings."""
    from uavoran.agent.config import DqnConfig, RunConfig, TrainConfig, field_docs
    from uavoran.model.spec import NetworkConfig

    docs = field_docs(RunConfig) | field_docs(DqnConfig) | field_docs(NetworkConfig)
    defaults = TrainConfig().flat()
    group = parser.add_argument_group("training config (TrainConfig fields: run, dqn, network)")
    for name, hint in config_fields():
        flag = "--" + name.replace("_", "-")
        default = defaults[name]
        shown = " ".join(map(str, default)) if isinstance(default, tuple) else default
        text = f"{docs[name]} (default: {shown})".replace("%", "%%")
        given = {"default": default} if name in ALWAYS_SET else {}
        if hint is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, help=text, **given)
            if name in CONFIG_ALIASES:
                alias, alias_help = CONFIG_ALIASES[name]
                group.add_argument(alias, dest=name, action="store_false", help=alias_help)
        elif typing.get_origin(hint) is tuple:
            kind = field_type(name, typing.get_args(hint)[0])
            group.add_argument(flag, type=kind, nargs="*", metavar="N", help=text)
        else:
            metavar = hint.__name__.upper()
            kind = field_type(name, hint)
            group.add_argument(flag, type=kind, metavar=metavar, help=text, **given)
    group.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=JSON",
        help="an env setting by its dotted path, e.g. env.reward.distance_weight=10 (repeatable)",
    )


def _config_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The config fields the command line sets (see :func:`add_config_options`)."""
    overrides = {}
    for name, hint in config_fields():
        value = getattr(args, name, None)
        if value is not None:
            overrides[name] = tuple(value) if typing.get_origin(hint) is tuple else value
    return overrides


def _train_config(args: argparse.Namespace, scenario: str, parent=None):
    """The run's config: the default learner's, or (with a ``parent``) the parent's own
    network, observation and reward (:func:`uavoran.agent.transfer.transfer_config`), then
    the fields, settings and map error the command line gives."""
    from uavoran.agent.config import check_run_size
    from uavoran.agent.transfer import default_config, transfer_config
    from uavoran.env.scenarios import get_scenario

    get_scenario(scenario)  # checks a scenario file before any work
    scenario = _scenario_ref(scenario)
    overrides = _config_overrides(args)
    if parent is not None:
        config = transfer_config(parent, scenario, **overrides)
    else:
        config = default_config(scenario, **overrides)
    config = config.with_settings(args.set) if args.set else config
    check_run_size(config)
    return replace(config, env=_with_map_error(config.env, args))


def _report(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    keys = (
        "model_id",
        "scenario",
        "parent",
        "converged",
        "convergence_episode",
        "convergence_time_s",
        "episodes_to_95_success",
        "energy_wh",
        "energy_wh_per_km2",
        "energy_method",
        "success_rate",
        "optimality_gap",
        "episodes",
        "model_episode",
        "train_time_s",
        "files",
    )
    lines = [f"  {k}: {_words(summary.get(k))}" for k in keys if k != "files"]
    lines += [f"  {name}: {path}" for name, path in (summary.get("files") or {}).items()]
    _emit(args, summary, f"trained {summary['model_id']}\n" + "\n".join(lines))


def _words(value: Any) -> str:
    """A summary value as a person reads it: no Python reprs (``None`` is "-", a float is
    short)."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def cmd_train(args: argparse.Namespace) -> int:
    from uavoran.agent.trainer import train, write_outputs

    check_out_dir(args.out, args.overwrite)
    result = train(_train_config(args, args.scenario), progress=not args.json)
    write_outputs(result, args.out)
    _report(args, result.summary | {"files": result.files})
    return 0


def cmd_pretrain(args: argparse.Namespace) -> int:
    if args.learner == "mlp-rl":
        return _pretrain_mlp_rl(args)
    from dataclasses import fields

    from uavoran.agent.pretrain import STATE_FILE, PretrainConfig, run

    out = Path(args.out)
    if (out / STATE_FILE).exists() and not args.overwrite:
        if not args.json:
            print(f"resuming the run in {out}", file=sys.stderr)
    else:
        check_out_dir(args.out, args.overwrite)
        if args.overwrite and (out / STATE_FILE).exists():
            (out / STATE_FILE).unlink()
    if args.max_episodes is not None or args.max_time_s is not None:
        raise UserError("--max-episodes and --max-time-s are budgets of --learner mlp-rl")
    names = {f.name for f in fields(PretrainConfig)}
    overrides: dict[str, Any] = {
        k: getattr(args, k) for k in ("cities", "seed", "updates") if k in names
    }
    overrides["labels"] = "td" if args.learner == "planning-rl" else "teacher"
    config = PretrainConfig(**{k: v for k, v in overrides.items() if v is not None})
    if args.address:
        from uavoran.cluster import one_cpu_task, ray_session

        with ray_session(args.address) as ray:
            task = one_cpu_task(ray, run)
            summary = ray.get(task.remote(config, out.resolve(), False))
    else:
        summary = run(config, out, progress=not args.json)
    _emit(
        args,
        summary,
        f"pre-trained {summary['model_id']} in {out}: {summary['updates']} updates, "
        f"{summary['cpu_s']:.0f} CPU-s (speed index {summary['speed_index']:.0f}); validation "
        f"(best at {summary['best_updates']}): success "
        f"{summary['validation']['success_rate']:.3f}, gap "
        f"{summary['validation']['optimality_gap']:.3f}",
    )
    return 0


def _pretrain_mlp_rl(args: argparse.Namespace) -> int:
    """The MLP generalist by reinforcement learning over the pool (the earlier generalist)."""
    from uavoran.agent.config import generalist_config
    from uavoran.agent.trainer import train, write_outputs
    from uavoran.env.generated import PRETRAIN_POOL

    cities = 64 if args.cities is None else args.cities
    if cities > 64:
        raise UserError("--learner mlp-rl trains on at most 64 cities")
    check_out_dir(args.out, args.overwrite)
    overrides: dict[str, Any] = {
        "seed": args.seed,
        "stop_on_convergence": False,
        "keep_best": True,
        "eval_every_episodes": 500,
        "max_episodes": 30_000,
    }
    for name in ("max_episodes", "max_time_s"):
        if getattr(args, name) is not None:
            overrides[name] = getattr(args, name)
    config = generalist_config(f"{PRETRAIN_POOL}-{cities}", **overrides)
    result = train(config, progress=not args.json)
    write_outputs(result, args.out)
    _report(args, result.summary | {"files": result.files})
    return 0


def cmd_transfer(args: argparse.Namespace) -> int:
    from uavoran.agent.trainer import train, write_outputs
    from uavoran.agent.transfer import run_chain
    from uavoran.model.generalist import load_model_ref

    parent = load_model_ref(args.from_model) if args.from_model else None
    if args.chain is not None:
        from uavoran.env.scenarios import get_scenario

        chain = [s.strip() for s in args.chain.split(",") if s.strip()]
        if not chain:
            raise UserError(f"--chain {args.chain!r} names no scenario: give A,B,...")
        if args.scenario:
            raise UserError("give --scenario (one city) or --chain (several), not both")
        if parent is not None and parent.plans:
            raise UserError(
                "--chain takes a Q-network parent; a planning parent fine-tunes one city "
                "(--scenario)"
            )
        files = [s for s in chain if s.lower().endswith(".toml")]
        if files:
            raise UserError(
                f"--chain takes scenario names (each stage writes <out>/<index>-<name>), not "
                f"scenario files such as {files[0]}; transfer into a file with --scenario"
            )
        for stage in chain:  # every stage checked before the first trains
            get_scenario(stage)
        for i, stage in enumerate(chain):
            check_out_dir(str(Path(args.out) / f"{i}-{stage}"), args.overwrite)
        results = run_chain(
            chain,
            _train_config(args, chain[0], parent),
            args.out,
            start=parent,
            progress=not args.json,
        )
        stages = [r.summary | {"files": r.files} for r in results]
        lines = [
            f"{s['scenario']:<14} {s['model_id']}  parent={s['parent']}  converged="
            f"{s['converged']}  episodes={s['episodes']}  eta_time={s['eta_time']:.2f}  "
            f"eta_energy={s['eta_energy']:.2f}"
            for s in stages
        ]
        _emit(args, {"chain": stages}, "\n".join(lines))
        return 0
    if parent is None or not args.scenario:
        raise UserError("transfer needs --from MODEL and --scenario NAME, or --chain A,B,...")
    check_out_dir(args.out, args.overwrite)
    if parent.plans:
        return _finetune_planning(args, parent)
    config = _train_config(args, args.scenario, parent)
    result = train(config, parent, progress=not args.json)
    write_outputs(result, args.out)
    _report(args, result.summary | {"files": result.files})
    return 0


FINETUNE_FIELDS = {"max_episodes": "episodes", "seed": "seed", "eval_every_episodes": "eval_every"}
"""The training options a planning parent's fine-tune takes, and its own names for them."""


def _finetune_planning(args: argparse.Namespace, parent) -> int:
    """``transfer`` from a planning model: the reward-only fine-tune of its residual map."""
    from uavoran.agent.finetune import FineTuneConfig, finetune
    from uavoran.agent.pretrain import write_json
    from uavoran.env.presets import training_env_config
    from uavoran.env.scenarios import get_scenario
    from uavoran.model.checkpoint import save_model

    get_scenario(args.scenario)  # checks a scenario file before any work
    overrides = _config_overrides(args)
    if overrides.get("straight_prior"):  # always set, to its default unless --no-prior
        del overrides["straight_prior"]
    other = sorted(set(overrides) - set(FINETUNE_FIELDS))
    if other or args.set:
        given = ", ".join("--" + n.replace("_", "-") for n in other) or "--set"
        raise UserError(
            f"a planning parent's fine-tune takes --max-episodes, --seed, --eval-every-episodes "
            f"and the map-error options, not {given}"
        )
    config = FineTuneConfig(**{FINETUNE_FIELDS[k]: v for k, v in overrides.items()})
    env = _with_map_error(training_env_config(_scenario_ref(args.scenario)), args)
    summary, tuned = finetune(parent, env, config, progress=not args.json)
    out = Path(args.out)
    save_model(out / "model.safetensors", tuned)
    write_json(out / "summary.json", summary)
    _emit(
        args,
        summary,
        f"fine-tuned {parent.model_id} in {env.scenario}: {summary['episodes']} episodes, "
        f"{summary['train_cpu_s']:.1f} CPU-s; converged={summary['converged']} at episode "
        f"{summary['convergence_episode']}; gap {summary['initial_optimality_gap']:.3f} -> "
        f"{summary['final_optimality_gap']:.3f} (planner on the given map "
        f"{summary['planner_on_given_map']['optimality_gap']:.3f}); lowest success "
        f"{summary['lowest_success_rate']:.3f}",
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    import numpy as np

    from uavoran.agent.config import TrainConfig, apply_spec
    from uavoran.agent.evaluation import EvaluationSet
    from uavoran.agent.parent import check_compatible
    from uavoran.model.generalist import load_model_ref
    from uavoran.model.policy import GreedyPolicy

    model = load_model_ref(args.model)
    scenario = _scenario_ref(args.scenario) if args.scenario else model.scenario
    if args.episodes < 1:
        raise UserError("--episodes must be at least 1")
    if model.plans:
        from uavoran.agent.pretrain import VALIDATION_SEED
        from uavoran.env.presets import training_env_config
        from uavoran.model.planning import PlanningPolicy

        # a planning network reads the map: the training env of the scenario flown; a
        # fine-tuned one flies its own city's map error unless told otherwise, and its own
        # evaluation set by default
        env = training_env_config(scenario)
        own_seed = VALIDATION_SEED
        tuned = model.config.get("env") if model.residuals else None
        if tuned is not None:
            own_seed = model.config["fine_tune"]["eval_seed"]
            if scenario == model.scenario:
                error = {k: tuned[k] for k in MAP_ERROR_FIELDS if tuned.get(k) is not None}
                env = replace(env, **error)
        env = _with_map_error(env, args)
        policy: Callable[[Any], Any] = PlanningPolicy.of(model)
    else:
        # the observation is the model's own (its spec), the rest of the env its run's
        config = apply_spec(TrainConfig.from_dict(model.config), model.flat_spec)
        env = _with_map_error(replace(config.env, scenario=scenario), args)  # unset: the run's
        own_seed = config.run.eval_seed
        policy = GreedyPolicy(model).actions
    seed = own_seed if args.seed is None else args.seed
    eval_set = EvaluationSet(env, args.episodes, seed)
    if not model.plans:
        check_compatible(model, eval_set.core.obs_dim, model.n_actions, env.observation, env)
    result, paths = eval_set.evaluate(policy, record_paths=True)
    report = {
        "model_id": model.model_id,
        "scenario": env.scenario,
        "episodes": args.episodes,
        "seed": seed,
        "held_out": seed != own_seed,
        "map_error": eval_set.core.map_errors[0].to_dict(),
        **result.to_dict(),
    }
    if args.plot:
        from uavoran.plots import EpisodeRoute, plot_radiomap

        shown = np.linspace(0, args.episodes - 1, min(args.routes, args.episodes)).astype(int)
        routes = [EpisodeRoute(f"episode {i}", paths[i], eval_set.optimal_paths[i]) for i in shown]
        report["plot"] = str(
            plot_radiomap(
                eval_set.core.true_maps[0],
                args.plot,
                routes=routes,
                title=f"{model.model_id} in {eval_set.core.scenario.name}: "
                "greedy policy vs the planner" + (" (true map)" if eval_set.has_map_error else ""),
            )
        )
    text = "\n".join(f"  {k}: {v}" for k, v in report.items())
    _emit(args, report, f"evaluated {model.model_id}\n{text}")
    return 0


TRANSFER_CITIES = "env1,env2,munich,etoile"
"""The transfer study's held-out cities unless ``--cities`` names others."""
TRANSFER_ARMS = "scratch,base,mlp-generalist,planning,planning-rl,paper-scratch,paper-base,sb3-dqn"
"""The transfer study's arms unless ``--arms`` names others."""


def cmd_experiment(args: argparse.Namespace) -> int:
    from uavoran.studies.runner import RunsFailed

    if args.seeds < 1:
        raise UserError("--seeds must be at least 1")
    if args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    try:
        if args.missions is not None and args.which != "twin":
            raise UserError(f"--missions: an option of experiment twin, not {args.which}")
        studies = {"transfer": _transfer_study, "paper": _paper_experiment, "twin": _twin_study}
        return studies[args.which](args)
    except RunsFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


def _paper_experiment(args: argparse.Namespace) -> int:
    from uavoran.agent.transfer import default_config
    from uavoran.studies.experiment import run_paper_experiment

    given = [f"--{n.replace('_', '-')}" for n in ("cities", "arms") if getattr(args, n)]
    given += ["--report-only"] if args.report_only else []
    if given:
        raise UserError(
            f"{', '.join(given)}: for experiment transfer; experiment paper flies the paper's "
            "cities (base, then env1, env2, munich, etoile) with its two arms"
        )
    config = default_config(straight_prior=not args.no_prior)
    if args.max_episodes:
        config = config.override(max_episodes=args.max_episodes)
    config = replace(config, env=_with_map_error(config.env, args))
    summary = run_paper_experiment(
        args.seeds,
        args.out,
        quick=args.quick,
        config=config,
        progress=not args.json,
        jobs=args.jobs,
        address=args.address,
    )
    table = Path(summary["files"]["table.md"]).read_text()
    _emit(args, summary, table + f"\nwrote {args.out}")
    return 0


def _twin_study(args: argparse.Namespace) -> int:
    from uavoran.env.scenarios import get_scenario
    from uavoran.studies.study import DEFAULT_MAP_ERROR
    from uavoran.studies.twin import TwinConfig, run_twin_study

    given = [f"--{n.replace('_', '-')}" for n in ("arms", "max_episodes") if getattr(args, n)]
    given += [f for f, on in (("--report-only", args.report_only), ("--no-prior", args.no_prior))
              if on]  # fmt: skip
    if args.quick and args.missions is not None:
        raise UserError("--quick sets 4 missions: give it or --missions, not both")
    if given:
        raise UserError(f"{', '.join(given)}: not options of experiment twin")
    cities = tuple(c.strip() for c in (args.cities or TRANSFER_CITIES).split(",") if c.strip())
    for city in cities:
        get_scenario(city)
    error = DEFAULT_MAP_ERROR | map_error_settings(args)
    if "map_error_seed" in error:
        raise UserError("experiment twin: the world of each seed is its own; no --map-error-seed")
    if not error["map_error_db"] > 0:
        raise UserError("experiment twin needs a map error (--map-error-db > 0): it fuses it")
    config = TwinConfig(
        missions=4 if args.quick else (args.missions or TwinConfig.missions),
        eval_episodes=10 if args.quick else TwinConfig.eval_episodes,
        finetune_episodes=48 if args.quick else TwinConfig.finetune_episodes,
        map_error_db=float(error["map_error_db"]),
        map_error_corr_m=float(error["map_error_corr_m"]),
    )
    summary = run_twin_study(
        args.seeds,
        args.out,
        cities,
        config,
        jobs=args.jobs,
        address=args.address,
        progress=not args.json,
    )
    table = (Path(args.out) / "table.md").read_text()
    _emit(args, summary, table + f"\nwrote {args.out}")
    return 0


def _transfer_study(args: argparse.Namespace) -> int:
    from uavoran.env.scenarios import get_scenario
    from uavoran.studies.study import DEFAULT_MAP_ERROR, run_transfer_study

    cities = tuple(c.strip() for c in (args.cities or TRANSFER_CITIES).split(",") if c.strip())
    arms = tuple(a.strip() for a in (args.arms or TRANSFER_ARMS).split(",") if a.strip())
    for city in cities:
        get_scenario(city)
    budget = args.max_episodes or (16 if args.quick else 3000)
    if budget < 1:
        raise UserError("--max-episodes must be at least 1")
    if "sb3-dqn" in arms and importlib.util.find_spec("stable_baselines3") is None:
        raise UserError(
            "the sb3-dqn arm needs Stable-Baselines3: pip install 'stable-baselines3>=2.4,<3'"
            " (or leave it out of --arms)"
        )
    summary = run_transfer_study(
        args.seeds,
        args.out,
        cities=cities,
        arms=arms,
        budget=budget,
        quick=args.quick,
        jobs=args.jobs,
        progress=not args.json,
        address=args.address,
        env_settings=DEFAULT_MAP_ERROR | map_error_settings(args),  # what is not given: 6 dB, 50 m
        report_only=args.report_only,
    )
    table = Path(summary["files"]["table.md"]).read_text()
    _emit(args, summary, table + f"\nwrote {args.out}")
    return 0


# ---------------------------------------------------------------------------- parser
DESCRIPTION = (
    "uav-oran: a UAV as a mobile O-RAN radio unit learns to fly to its users while avoiding "
    "radio outage (Dueling DDQN, transfer between cities), and the O-RAN system that runs it "
    "(Zenoh, Shared Data Layer, xApp, rApp, UAV agents). Every command takes --json."
)


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless it has none (None, False), its help
    already says it, or the option is a bare switch (``--no-stop``: off unless given)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        switch = action.nargs == 0 and not isinstance(action, argparse.BooleanOptionalAction)
        if (
            "default" not in text.lower()
            and default not in (None, False, argparse.SUPPRESS)
            and action.option_strings
            and not switch
        ):
            text += (" " if text else "") + "(default: %(default)s)"
        return text


def use_defaults_help(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Give ``parser`` and all its subcommands :class:`DefaultsHelpFormatter`."""
    parser.formatter_class = DefaultsHelpFormatter
    for action in parser._actions:
        has_default = action.default not in (None, False, argparse.SUPPRESS)
        if action.help is None and action.option_strings and has_default and action.nargs != 0:
            action.help = "(default: %(default)s)"  # (argparse prints no help line without)
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                use_defaults_help(child)
    return parser


def build_parser() -> argparse.ArgumentParser:
    """The library's command parser; services add their subcommands to it."""
    from uavoran import __version__

    parser = argparse.ArgumentParser(prog="uavoran", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"uavoran {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    js = argparse.ArgumentParser(add_help=False)
    js.add_argument("--json", action="store_true", help="print JSON")
    maperr = argparse.ArgumentParser(add_help=False)
    add_map_error_options(maperr)

    rm = sub.add_parser("radiomap", help="generate, plot, ray-trace or import radio maps")
    rsub = rm.add_subparsers(dest="radiomap_command", required=True)
    p = rsub.add_parser(
        "generate",
        parents=[js, maperr],
        help="write a scenario's radio map (.npz; with a map error, the true map)",
    )
    p.add_argument("--scenario", required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_generate)
    p = rsub.add_parser(
        "plot",
        parents=[js, maperr],
        help="outage heat map PNG of a map or scenario (with a map error, the true map)",
    )
    p.add_argument("map", help="scenario name or .npz radio map")
    p.add_argument("--out", required=True, type=image_path, help="PNG path")
    p.add_argument("--trajectory", help="JSON trajectory ([[x, y], ...] or plan --json output)")
    p.set_defaults(func=cmd_plot)
    p = rsub.add_parser("raytrace", parents=[js], help="ray-trace a real city with Sionna RT")
    p.add_argument("--scene", required=True, help="munich, etoile, florence or san_francisco")
    p.add_argument("--out", help="output .npz (default: the shipped map in the package)")
    p.add_argument("--cell-size-m", type=real(above=0), default=5.0)
    p.add_argument("--altitude-m", type=real(above=0), default=None)
    p.add_argument(
        "--samples-per-tx",
        type=at_least(1),
        default=2 * 10**7,
        help="rays per sector (default: as the shipped maps; 10**6 is ~10x faster)",
    )
    p.add_argument("--max-depth", type=at_least(0), default=3)
    p.set_defaults(func=cmd_raytrace)
    p = rsub.add_parser("import-p2m", parents=[js], help="import Wireless InSite .p2m grids")
    p.add_argument("files", nargs="+", help="one power file per transmitter, or one SINR file")
    p.add_argument("--out", required=True, help="output .npz")
    p.add_argument("--kind", choices=["auto", "power", "sinr"], default="auto")
    p.add_argument("--noise-dbm", type=real(), help="noise floor [dBm] (default -95)")
    p.add_argument("--sir", action="store_true", help="no noise: SIR instead of SINR")
    p.add_argument("--threshold-db", type=real(), default=0.0, help="outage threshold [dB]")
    p.add_argument("--area-m", type=parse_xy, help="rescale to W,H metres")
    p.add_argument("--cell-size-m", type=real(above=0), help="resample to this cell size [m]")
    p.add_argument("--altitude-m", type=real(above=0), help="UAV altitude (default: the z column)")
    p.add_argument("--name", help="map name (default: the first file's stem)")
    p.set_defaults(func=cmd_import_p2m)

    p = sub.add_parser("scenarios", parents=[js], help="list the named scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser(
        "plan",
        parents=[js, maperr],
        help="exact optimal trajectory (A*, eq. 1 cost) on the map given; with a map error "
        "also its cost on the true map and the oracle's there",
    )
    p.add_argument("--scenario", required=True)
    p.add_argument("--start", type=parse_xy, required=True, help="X,Y [m]")
    p.add_argument("--target", type=parse_xy, required=True, help="X,Y [m]")
    p.add_argument("--tolerance-m", type=real(0), default=30.0)
    p.add_argument(
        "--step-m", type=real(1.0, at_most=1000.0), default=10.0, help="lattice step [m]"
    )
    p.add_argument("--step-weight", type=real(0), default=1.0, help="w1 of eq. 1")
    p.add_argument("--outage-weight", type=real(0), default=10.0, help="w2 of eq. 1")
    p.add_argument(
        "--plot", type=image_path, help="also write the path over the radio map to this PNG"
    )
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("demand", parents=[js], help="UAV position serving the most users")
    p.add_argument("--scenario", required=True)
    p.add_argument("--users", required=True, help="JSON file of user positions [m]")
    p.add_argument("--sinr-threshold-db", type=real(), default=15.0)
    p.add_argument(
        "--within",
        choices=["target-area", "map"],
        default="map",
        help="candidate UAV positions: the whole map or the scenario's target area",
    )
    p.set_defaults(func=cmd_demand)

    no_prior = argparse.ArgumentParser(add_help=False)
    no_prior.add_argument(
        "--no-prior", action="store_true", help=CONFIG_ALIASES["straight_prior"][1]
    )
    learn = argparse.ArgumentParser(add_help=False)
    learn.add_argument("--out", required=True, help="output folder")
    learn.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    add_config_options(learn)
    p = sub.add_parser(
        "train", parents=[js, learn, maperr], help="train from scratch (Dueling DDQN)"
    )
    p.add_argument("--scenario", required=True)
    p.set_defaults(func=cmd_train)
    p = sub.add_parser(
        "pretrain",
        parents=[js],
        help="pre-train the planning generalist over generated cities (distilled from the "
        "exact optimum; resumes the run in --out)",
    )
    p.add_argument("--out", required=True, help="output folder (a run's state there resumes)")
    p.add_argument(
        "--learner",
        choices=("distill", "planning-rl", "mlp-rl"),
        default="distill",
        help="distill: the planning network from the exact teacher (default); planning-rl: "
        "the same network by reinforcement learning alone (one-step returns on its own plan, "
        "the ablation without the teacher); mlp-rl: the MLP generalist by reinforcement "
        "learning alone",
    )
    p.add_argument(
        "--cities",
        type=at_least(1, at_most=4096),
        help="generated cities gen-0 ... gen-(N-1) (default 256; mlp-rl: 64, at most 64)",
    )
    p.add_argument("--updates", type=at_least(1), help="distillation updates (default 1500)")
    p.add_argument("--seed", type=at_least(0), default=0)
    p.add_argument(
        "--address", help="run on the Ray cluster at this address (the folder must be shared)"
    )
    p.add_argument("--max-episodes", type=at_least(1), help="mlp-rl: episode budget (30000)")
    p.add_argument(
        "--max-time-s",
        type=real(above=0),
        help="mlp-rl: training-time budget [s], evaluations excluded",
    )
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    p.set_defaults(func=cmd_pretrain)
    p = sub.add_parser(
        "transfer",
        parents=[js, learn, maperr],
        help="transfer learning / Algorithm 1 (the parent's map error is not inherited)",
    )
    p.add_argument(
        "--from",
        dest="from_model",
        help="parent model (.safetensors), or a shipped one: generalist (planning), mlp-generalist",
    )
    p.add_argument("--scenario", help="target scenario")
    p.add_argument("--chain", help="continual transfer chain, e.g. base,env1,env2,munich")
    p.set_defaults(func=cmd_transfer)
    p = sub.add_parser(
        "evaluate",
        parents=[js, maperr],
        help="score a model's greedy policy against the planner (map error unset: its run's)",
    )
    p.add_argument(
        "model",
        help="model file (.safetensors), or a shipped one: generalist (planning), mlp-generalist",
    )
    p.add_argument("--scenario", help="scenario to fly in (default: the model's own)")
    p.add_argument(
        "--episodes", type=at_least(1, 100_000), default=200, help="fixed evaluation episodes"
    )
    p.add_argument(
        "--seed",
        type=at_least(0),
        help="seed of the episodes (default: the model's evaluation seed, the set its training "
        "was scored on; any other seed draws held-out episodes)",
    )
    p.add_argument(
        "--plot", type=image_path, help="PNG of flown vs optimal routes over the outage map"
    )
    p.add_argument("--routes", type=at_least(1), default=2, help="episodes drawn in --plot")
    p.set_defaults(func=cmd_evaluate)
    p = sub.add_parser(
        "experiment",
        parents=[js, no_prior, maperr],
        help="the studies: the paper's Table I, the transfer study, the twin study",
    )
    p.add_argument(
        "which",
        choices=["paper", "transfer", "twin"],
        help="paper: Table I; transfer: the paired study of every arm in held-out cities; "
        "twin: missions in sequence, each planned on the map fused from the flights before",
    )
    p.add_argument(
        "--missions", type=at_least(1), help="twin: missions flown in sequence (default 30)"
    )
    p.add_argument("--cities", help=f"transfer, twin: held-out cities (default {TRANSFER_CITIES})")
    p.add_argument(
        "--arms", help=f"transfer: arms, scratch always compared against (default {TRANSFER_ARMS})"
    )
    p.add_argument("--seeds", type=at_least(1), default=5)
    p.add_argument("--out", required=True)
    p.add_argument("--quick", action="store_true", help="CI-sized budgets (not for reporting)")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="transfer: train nothing, build the table from the runs' summaries in --out",
    )
    p.add_argument(
        "--max-episodes",
        type=at_least(1),
        help="episode budget of every run (transfer: the fixed budget, default 3000)",
    )
    p.add_argument(
        "--jobs",
        type=at_least(1),
        default=1,
        help="CPUs of the local Ray the study starts: runs trained at once, one CPU and one "
        "thread each (ignored with --address)",
    )
    p.add_argument(
        "--address",
        help="an existing Ray cluster to run the study on (host:port of its head, as `ray start "
        "--head` prints it; default: RAY_ADDRESS, else a local Ray on this machine)",
    )
    p.set_defaults(func=cmd_experiment)
    return parser


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse and dispatch; user errors become ``error: ...`` and exit status 2, Ctrl-C
    ``stopped`` and 130, a reader that closed the pipe (``... --json | head``) a quiet 141:
    no traceback."""
    args = use_defaults_help(parser).parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # what is still buffered for the closed pipe would fail again at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the library commands alone."""
    return run(build_parser(), argv)
