"""The ``uavoran`` console script: the library's commands plus the system commands.

System commands: ``demo`` (the main job), ``up`` (everything on this machine), ``watch``
(live telemetry) and ``serve router|sdl|rapp|xapp|uav`` (one part on its own).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from services.launcher import System, SystemConfig, SystemSettings
from uavoran.argtypes import at_least, real
from uavoran.cli import add_map_error_options, build_parser, map_error_settings, run
from uavoran.errors import UserError
from uavoran.jsonio import strict_json


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the system up, one mission end to end, a summary and a picture."""
    from services.demo import DemoOptions, run_demo
    from services.runtime import setup_logging
    from uavoran.radio.map_error import REALISTIC_MAP_ERROR

    setup_logging("WARNING" if not args.verbose else None)
    options = DemoOptions(
        scenario=args.scenario,
        finetune_episodes=args.finetune_episodes,
        out=Path(args.out),
        timeout_s=args.timeout_s,
        map_error=REALISTIC_MAP_ERROR | map_error_settings(args),
    )
    out = (lambda line: print(line, flush=True)) if args.verbose else (lambda _line: None)
    # with --json the progress goes to stderr and stdout holds the summary alone
    progress = contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext()
    with progress:
        print("starting uav-oran: Zenoh router, SDL, xApp, rApp, UAV agent ...", flush=True)
        with System(system_config(args, default_port=0), out=out) as system:
            print(f"system up (rApp {system.rapp_url}/docs, data in {system.config.data_dir})")
            summary = run_demo(system, options)
    if args.json:
        print(strict_json(summary, indent=2), flush=True)
    return 0


def serve_router() -> int:
    """A Zenoh router session (for machines without ``zenohd``) until SIGINT/SIGTERM."""
    from services.runtime import setup_logging, stop_signals
    from uavoran.wire import ZenohSettings, open_session

    setup_logging()
    settings = ZenohSettings(zenoh_mode="router")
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


def system_config(args: argparse.Namespace, default_port: int | None = None) -> SystemConfig:
    """The :class:`SystemConfig` of ``up``'s and ``demo``'s options: an option given wins,
    else its ``UAVORAN_*`` variable, else the default (``default_port``: every port's, for
    ``demo``, which runs on free ports; None: the standard ones)."""
    try:
        settings = SystemSettings()
    except ValueError as exc:  # pydantic's ValidationError: a malformed UAVORAN_* value
        raise UserError(f"bad UAVORAN_* setting: {exc}".replace("\n", " ")) from None
    given = {
        "uavs": args.uavs,
        "data_dir": Path(args.data_dir) if args.data_dir else None,
        "database_url": args.database_url,
        "zenoh_port": args.zenoh_port,
        "rapp_port": args.rapp_port,
        "xapp_port": args.xapp_port,
        "sdl_port": args.sdl_port,
        "bootstrap_root": args.bootstrap_root,
        "bootstrap_episodes": args.bootstrap_episodes,
    }
    if default_port is not None:
        for name in ("zenoh_port", "rapp_port", "xapp_port", "sdl_port"):
            if given[name] is None and name not in settings.model_fields_set:
                given[name] = default_port
    return SystemConfig.from_settings(settings, **{k: v for k, v in given.items() if v is not None})


def cmd_up(args: argparse.Namespace) -> int:
    """The whole system on this machine until Ctrl-C."""
    from services.runtime import setup_logging, stop_signals

    setup_logging()
    with stop_signals() as stop, System(system_config(args), stop=stop) as system:
        if args.json:
            print(strict_json(up_event(system), sort_keys=False), flush=True)
        else:
            print_up(system)
        while not stop.wait(1.0):
            system.supervise()  # restarts a part that died; raises if one keeps dying
    return 0


def up_event(system: System) -> dict[str, object]:
    """What ``up --json`` prints once the system is up: one JSON object."""
    return {
        "event": "up",
        "rapp_url": system.rapp_url,
        "xapp_url": system.xapp_url,
        "sdl_url": system.sdl_url,
        "zenoh": system.zenoh_endpoint,
        "uavs": system.alive_uavs(),
        "data_dir": str(system.config.data_dir),
        "api_token": system.api_token,
    }


def print_up(system: System) -> None:
    """What ``up`` prints once the system is up."""
    print(
        f"uav-oran is up: rApp {system.rapp_url} (API docs {system.rapp_url}/docs), "
        f"xApp {system.xapp_url}, SDL {system.sdl_url}, Zenoh {system.zenoh_endpoint}, "
        f"UAVs {', '.join(system.alive_uavs())}. Ctrl-C stops everything.\n"
        "API token (Authorization: Bearer ...) for POST /v1/missions, DELETE "
        f"/v1/missions/{{id}}, POST /v1/trainings and POST /v1/scenarios: "
        f"{system.api_token}",
        flush=True,
    )


def cmd_watch(args: argparse.Namespace) -> int:
    """Print telemetry and mission status live until Ctrl-C (or ``--count`` samples)."""
    from services.runtime import stop_signals
    from services.watch import watch
    from uavoran.wire import ZenohSettings, open_session
    from uavoran.wire.errors import WireError

    try:
        session = open_session(ZenohSettings())
    except WireError as exc:
        raise UserError(f"{exc} (is `uavoran up` running?)") from None
    try:
        with stop_signals() as stop:
            if not args.json:
                print(f"watching {args.uav_id} (Ctrl-C to stop)", flush=True)
            out = lambda line: print(line, flush=True)  # noqa: E731
            watch(session, args.uav_id, out, stop, args.count, as_json=args.json)
    finally:
        session.close()
    return 0


STANDARD_PORTS = {"zenoh": 7447, "rapp": 8000, "xapp": 8001, "sdl": 8002}
"""``up``'s ports when neither an option nor a ``UAVORAN_*`` variable sets them."""


def add_system_options(p: argparse.ArgumentParser, uavs: int, free_ports: bool) -> None:
    """Options shared by ``up`` and ``demo``: UAVs, data, ports (``free_ports``: an unset port
    is a free one, as ``demo`` runs). An option left out takes its ``UAVORAN_*`` variable."""
    p.add_argument("--uavs", type=at_least(1), default=uavs, help="number of UAV agents")
    p.add_argument(
        "--data-dir",
        help="database and files (default $UAVORAN_DATA_DIR, else ~/.local/share/uavoran)",
    )
    p.add_argument(
        "--database-url", help="SQLAlchemy URL (default $UAVORAN_DATABASE_URL, else SQLite)"
    )
    port = at_least(0, at_most=65535)

    def fallback(name: str) -> str:
        return "a free one" if free_ports else str(STANDARD_PORTS[name])

    p.add_argument(
        "--zenoh-port", type=port, help=f"embedded router (0: free; default {fallback('zenoh')})"
    )
    for name in ("rapp", "xapp", "sdl"):
        p.add_argument(
            f"--{name}-port",
            type=port,
            help=f"{name} REST (0: free; default $UAVORAN_{name.upper()}_PORT, else "
            f"{fallback(name)})",
        )
    p.add_argument(
        "--bootstrap-root",
        choices=["generalist", "base"],
        help="the root model the rApp gives an empty registry: the shipped planning "
        "generalist, or base trained from scratch (default $UAVORAN_RAPP_BOOTSTRAP_ROOT, "
        "else generalist)",
    )
    p.add_argument(
        "--bootstrap-episodes",
        type=at_least(1),
        help="episodes of the base training the rApp runs when the registry is empty and "
        "the root is base (default $UAVORAN_RAPP_BOOTSTRAP_EPISODES, else 1200)",
    )


def build_system_parser() -> argparse.ArgumentParser:
    """The full parser: library commands plus system commands."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    js = argparse.ArgumentParser(add_help=False)
    js.add_argument("--json", action="store_true", help="print JSON")
    p = sub.add_parser(
        "demo",
        parents=[js],
        help="the main job: a mission end to end in a ray-traced city (--json: the summary)",
    )
    p.add_argument("--scenario", default="munich", help="the mission's city")
    p.add_argument(
        "--finetune-episodes", type=at_least(1), default=400, help="UAV fine-tune budget"
    )
    p.add_argument("--out", default="out/demo", help="folder for the picture and summary")
    p.add_argument("--timeout-s", type=real(above=0), default=1800.0, help="give up after [s]")
    p.add_argument("--verbose", action="store_true", help="show every service's log")
    add_map_error_options(p)
    add_system_options(p, uavs=1, free_ports=True)
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("serve", help="run one part on its own (settings: UAVORAN_* variables)")
    p.add_argument("part", choices=["router", *SERVICES])
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser(
        "up",
        parents=[js],
        help="the whole system on this machine, until Ctrl-C (--json: one object once up)",
    )
    add_system_options(p, uavs=1, free_ports=False)
    p.set_defaults(func=cmd_up)
    p = sub.add_parser(
        "watch",
        parents=[js],
        help="print telemetry and mission status live (--json: one object per event)",
    )
    p.add_argument("uav_id", nargs="?", default="*", help="one UAV (default: every UAV)")
    p.add_argument(
        "--count", type=at_least(0), default=0, help="stop after this many samples (0: never)"
    )
    p.set_defaults(func=cmd_watch)
    return parser


def scenario_names() -> list[str]:
    """The names ``--scenario`` completes to: the library's scenarios and pools."""
    from uavoran.env.generated import PRETRAIN_POOL
    from uavoran.env.scenarios import SCENARIOS

    return [*SCENARIOS, PRETRAIN_POOL]


def completion_preamble() -> dict[str, str]:
    """The shell functions behind ``--scenario``'s completion: the scenario names, and
    ``.toml`` scenario files."""
    names = " ".join(scenario_names())
    return {
        "bash": f"""
_uavoran_scenarios() {{
  compgen -W "{names}" -- "$1"
  compgen -f -X '!*.toml' -- "$1"
  compgen -d -- "$1"
}}
""",
    }


def add_completion(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``uavoran completion bash|zsh|tcsh``: the shell completion script (shtab), with the
    scenario names completed after every ``--scenario``."""
    import shtab

    names = " ".join(scenario_names())
    spec = {"bash": "_uavoran_scenarios", "zsh": f"({names})", "tcsh": f"({names})"}

    def mark(p: argparse.ArgumentParser) -> None:
        for action in p._actions:
            if action.dest == "scenario":
                action.complete = spec  # type: ignore[attr-defined]  # shtab's attribute
            if isinstance(action, argparse._SubParsersAction):
                for child in action.choices.values():
                    mark(child)

    mark(parser)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.add_parser(
        "completion", help='print the shell completion script: eval "$(uavoran completion bash)"'
    )
    p.add_argument("shell", choices=shtab.SUPPORTED_SHELLS)

    def print_completion(args: argparse.Namespace) -> int:
        preamble = completion_preamble().get(args.shell, "")  # the shell's own, if any
        print(shtab.complete(parser, args.shell, preamble=preamble))
        return 0

    p.set_defaults(func=print_completion)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run(add_completion(build_system_parser()), argv)
