"""The ``uavoran`` console script: the library's commands plus the system commands.

System commands: ``demo`` (the main job), ``up`` (everything on this machine), ``watch``
(live telemetry) and ``serve router|sdl|rapp|xapp|uav`` (one part on its own).
"""

from __future__ import annotations

import argparse
import importlib
import logging
from collections.abc import Sequence
from pathlib import Path

from services.launcher import System, SystemConfig
from uavoran.cli import build_parser, run
from uavoran.errors import UserError
from uavoran.wire.settings import default_data_dir


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the system up, one mission end to end, a summary and a picture."""
    from services.demo import DemoOptions, run_demo
    from services.runtime import setup_logging

    setup_logging("WARNING" if not args.verbose else None)
    options = DemoOptions(
        scenario=args.scenario,
        finetune_episodes=args.finetune_episodes,
        out=Path(args.out),
        timeout_s=args.timeout_s,
    )
    out = (lambda line: print(line, flush=True)) if args.verbose else (lambda _line: None)
    print("starting uav-oran: Zenoh router, SDL, xApp, rApp, UAV agent ...", flush=True)
    with System(system_config(args), out=out) as system:
        print(f"system up (rApp {system.rapp_url}/docs, data in {system.config.data_dir})")
        run_demo(system, options)
    return 0


def serve_router() -> int:
    """A Zenoh router session (for machines without ``zenohd``) until SIGINT/SIGTERM."""
    from services.runtime import setup_logging, stop_signals
    from uavoran.wire import Settings, open_session

    setup_logging()
    settings = Settings(zenoh_mode="router")
    with stop_signals() as stop, open_session(settings):
        logging.getLogger("uavoran.router").info(
            "Zenoh router listening on %s", settings.zenoh_listen
        )
        stop.wait()
    return 0


SERVICES = {
    "sdl": "services.shared_data_layer.app",
    "rapp": "services.non_rt_ric.app",
    "xapp": "services.near_rt_ric.app",
    "uav": "services.uav_oru.app",
}
"""``uavoran serve PART``: the module whose ``main()`` runs the part."""


def cmd_serve(args: argparse.Namespace) -> int:
    """Run one part of the system on its own until Ctrl-C."""
    from uavoran.wire.errors import WireError

    try:
        if args.part == "router":
            return serve_router()
        return importlib.import_module(SERVICES[args.part]).main()
    except WireError as exc:  # e.g. no router to connect to: say so, without a traceback
        raise UserError(str(exc)) from None


def system_config(args: argparse.Namespace) -> SystemConfig:
    """The :class:`SystemConfig` of ``up``'s and ``demo``'s options."""
    return SystemConfig(
        uavs=args.uavs,
        data_dir=Path(args.data_dir) if args.data_dir else default_data_dir(),
        database_url=args.database_url,
        zenoh_port=args.zenoh_port,
        rapp_port=args.rapp_port,
        xapp_port=args.xapp_port,
        sdl_port=args.sdl_port,
        bootstrap_episodes=args.bootstrap_episodes,
    )


def cmd_up(args: argparse.Namespace) -> int:
    """The whole system on this machine until Ctrl-C."""
    from services.runtime import setup_logging, stop_signals

    setup_logging()
    with stop_signals() as stop, System(system_config(args)) as system:
        print(
            f"uav-oran is up: rApp {system.rapp_url} (API docs {system.rapp_url}/docs), "
            f"xApp {system.xapp_url}, SDL {system.sdl_url}, Zenoh {system.zenoh_endpoint}, "
            f"UAVs {', '.join(system.alive_uavs())}. Ctrl-C stops everything.\n"
            f"API token (Authorization: Bearer ...) for POST /v1/missions and /v1/trainings: "
            f"{system.api_token}",
            flush=True,
        )
        while not stop.wait(1.0):
            if dead := system.dead_parts():
                raise UserError(f"{', '.join(dead)} exited (see its log above); stopping")
    return 0


def cmd_watch(args: argparse.Namespace) -> int:
    """Print telemetry and mission status live until Ctrl-C (or ``--count`` samples)."""
    from services.runtime import stop_signals
    from services.watch import watch
    from uavoran.wire import Settings, open_session
    from uavoran.wire.errors import WireError

    try:
        session = open_session(Settings())
    except WireError as exc:
        raise UserError(f"{exc} (is `uavoran up` running?)") from None
    try:
        with stop_signals() as stop:
            print(f"watching {args.uav_id} (Ctrl-C to stop)", flush=True)
            watch(session, args.uav_id, lambda line: print(line, flush=True), stop, args.count)
    finally:
        session.close()
    return 0


def add_system_options(p: argparse.ArgumentParser, uavs: int, ports: int | None = None) -> None:
    """Options shared by ``up`` and ``demo``: UAVs, data, ports (``ports``: every port's
    default, None for the standard ones)."""
    p.add_argument("--uavs", type=int, default=uavs, help="number of UAV agents")
    p.add_argument("--data-dir", help="database and files (default ~/.local/share/uavoran)")
    p.add_argument("--database-url", default="", help="SQLAlchemy URL (default SQLite)")
    p.add_argument(
        "--zenoh-port",
        type=int,
        default=7447 if ports is None else ports,
        help="embedded router (0: free)",
    )
    p.add_argument(
        "--rapp-port",
        type=int,
        default=8000 if ports is None else ports,
        help="rApp REST (0: free)",
    )
    p.add_argument(
        "--xapp-port",
        type=int,
        default=8001 if ports is None else ports,
        help="xApp REST (0: free)",
    )
    p.add_argument(
        "--sdl-port", type=int, default=8002 if ports is None else ports, help="SDL REST (0: free)"
    )
    p.add_argument(
        "--bootstrap-episodes",
        type=int,
        default=1200,
        help="episodes of the base training the rApp runs when the registry is empty",
    )


def build_system_parser() -> argparse.ArgumentParser:
    """The full parser: library commands plus system commands."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.add_parser("demo", help="the main job: a mission end to end in a ray-traced city")
    p.add_argument("--scenario", default="munich", help="the mission's city")
    p.add_argument("--finetune-episodes", type=int, default=400, help="UAV fine-tune budget")
    p.add_argument("--out", default="out/demo", help="folder for the picture and summary")
    p.add_argument("--timeout-s", type=float, default=1800.0, help="give up after [s]")
    p.add_argument("--verbose", action="store_true", help="show every service's log")
    add_system_options(p, uavs=1, ports=0)
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("serve", help="run one part on its own (settings: UAVORAN_* variables)")
    p.add_argument("part", choices=["router", *SERVICES])
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser("up", help="the whole system on this machine, until Ctrl-C")
    add_system_options(p, uavs=1)
    p.set_defaults(func=cmd_up)
    p = sub.add_parser("watch", help="print telemetry and mission status live")
    p.add_argument("uav_id", nargs="?", default="*", help="one UAV (default: every UAV)")
    p.add_argument("--count", type=int, default=0, help="stop after this many samples")
    p.set_defaults(func=cmd_watch)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run(build_system_parser(), argv)
