"""The ``uavoran`` console script: the library's commands plus the system commands.

System commands so far: ``demo`` and ``serve router|sdl``. (``serve rapp|xapp|uav``, ``up``
and ``watch`` arrive with those services.)
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from uavoran.cli import build_parser, run, scenario_areas


def cmd_demo(args: argparse.Namespace) -> int:
    """One mission's library half, end to end, on a ray-traced city: users -> demand target ->
    exact optimal trajectory -> flown in the Gymnasium env -> summary and picture."""
    import gymnasium as gym

    from uavoran.demand import DemandConfig, identify_target
    from uavoran.env import ENV_ID, get_scenario
    from uavoran.env.core import actions_along
    from uavoran.planner import Planner, TrajectoryCost
    from uavoran.plots import plot_radiomap

    scenario = get_scenario(args.scenario)
    radio_map = scenario.radio_map()
    rng = np.random.default_rng(args.seed)
    print(f"scenario {scenario.name}: {scenario.description}")
    print(
        f"  radio map {radio_map.shape[1]} x {radio_map.shape[0]} cells of "
        f"{radio_map.cell_size_m:g} m at {radio_map.altitude_m:g} m, "
        f"mean outage {radio_map.stats()['mean_outage']:.3f} ({radio_map.meta.get('source')})"
    )

    users = scenario.target_area.sample(rng, (40,))
    env = gym.make(ENV_ID, scenario=scenario.name).unwrapped
    sampler = env.core.sampler
    demand = identify_target(users, sampler.candidates_m, radio_map.altitude_m, DemandConfig())
    start = sampler.starts_m[rng.integers(len(sampler.starts_m))]
    print(
        f"demand: 40 users -> target ({demand.target_xy_m[0]:.0f}, {demand.target_xy_m[1]:.0f}) m"
        f" serves {demand.served_users}/40 users"
    )

    cost = TrajectoryCost()
    plan = Planner(radio_map, step_m=env.config.step_m, cost=cost).plan(start, demand.target_xy_m)
    print(
        f"optimal plan: {plan.steps} steps, {plan.outage_events:.2f} expected outage events, "
        f"cost {plan.cost:.2f}"
    )

    env.reset(seed=args.seed, options={"start_xy_m": start, "target_xy_m": demand.target_xy_m})
    flown, outages, reached = [start.copy()], [], False
    for action in actions_along(plan.path_xy_m, env.config.step_m):
        _, _, reached, _, info = env.step(action)
        flown.append(info["position_xy_m"])
        outages.append(info["outage"])
    env_cost = cost.of(np.asarray(outages))
    print(
        f"flown in {scenario.name}: reached={reached}, {len(outages)} steps, "
        f"cost {env_cost:.2f} (planner {plan.cost:.2f})"
    )

    out_dir = Path(args.out)
    png = plot_radiomap(
        radio_map,
        out_dir / "demo_trajectory.png",
        areas=scenario_areas(scenario),
        users_xy_m=users,
        trajectories={"optimal trajectory": np.asarray(flown)},
        points={"start": start, "target p*": demand.target_xy_m},
    )
    summary = {
        "scenario": scenario.name,
        "target": demand.to_dict()["target"],
        "served_users": demand.served_users,
        "plan": {k: v for k, v in plan.to_dict().items() if k != "path"},
        "flown": {"reached": bool(reached), "steps": len(outages), "cost": env_cost},
        "picture": str(png),
    }
    (out_dir / "demo_summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {png} and {out_dir / 'demo_summary.json'}")
    return 0


def serve_router() -> int:
    """A Zenoh router session (for machines without ``zenohd``) until SIGINT/SIGTERM."""
    import logging
    import signal
    import threading

    from uavoran.wire import Settings, open_session

    logging.basicConfig(level="INFO", format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = Settings(zenoh_mode="router")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with open_session(settings):
        logging.getLogger("uavoran.router").info("Zenoh router listening on %s",
                                                 settings.zenoh_listen)
        stop.wait()
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    """Run one part of the system on its own until Ctrl-C."""
    from uavoran.errors import UserError
    from uavoran.wire.errors import WireError

    try:
        if args.part == "router":
            return serve_router()
        from services.shared_data_layer.app import main as sdl_main

        return sdl_main()
    except WireError as exc:  # e.g. no router to connect to: say so, without a traceback
        raise UserError(str(exc)) from None


def build_system_parser() -> argparse.ArgumentParser:
    """The full parser: library commands plus system commands."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.add_parser("demo", help="the main job: a mission end to end in a ray-traced city")
    p.add_argument("--scenario", default="munich")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/demo", help="folder for the picture and summary")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("serve", help="run one part on its own (settings: UAVORAN_* variables)")
    p.add_argument("part", choices=["router", "sdl"])
    p.set_defaults(func=cmd_serve)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run(build_system_parser(), argv)
