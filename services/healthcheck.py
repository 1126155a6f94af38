"""``python -m services.healthcheck [PART]``: exit 0 when a part of the system that runs on
this machine is healthy, 1 otherwise (a container's HEALTHCHECK).

- ``sdl``, ``rapp``, ``xapp``: ``GET http://127.0.0.1:{port}/health`` answers 200 (the port of
  the part's settings: UAVORAN_SDL_PORT, UAVORAN_RAPP_PORT, UAVORAN_XAPP_PORT);
- ``uav``: the liveliness token ``oran/v1/uav/{uav_id}/alive`` of UAVORAN_UAV_ID is up on the
  router of UAVORAN_ZENOH_CONNECT;
- ``router``: a Zenoh client session opens on the router's listen endpoint.

Without PART, the part is the one this container serves: the word after ``serve`` in the
command line of process 1 (``uavoran serve PART``, the image's entry point).
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Callable, Sequence
from pathlib import Path

import httpx

from services.near_rt_ric.settings import XappSettings
from services.non_rt_ric.settings import RappSettings
from services.shared_data_layer.settings import SdlSettings
from services.uav_oru.settings import UavSettings
from uavoran.wire import keys
from uavoran.wire.errors import WireError
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

TIMEOUT_S = 3.0
"""How long a check waits for an answer [s]."""


def url_healthy(url: str, timeout_s: float = TIMEOUT_S) -> bool:
    """Whether ``GET {url}/health`` answers 200 within ``timeout_s`` [s]."""
    try:
        return httpx.get(f"{url}/health", timeout=timeout_s).status_code == 200
    except httpx.HTTPError:
        return False


def rest_healthy(port: int) -> bool:
    """Whether ``GET /health`` on 127.0.0.1:``port`` answers 200."""
    return url_healthy(f"http://127.0.0.1:{port}")


def uav_alive(settings: UavSettings | None = None) -> bool:
    """Whether the liveliness token of ``settings.uav_id`` is up (default: the environment's
    UAV agent)."""
    settings = settings or UavSettings()
    try:
        with open_session(settings) as session:
            replies = session.liveliness().get(keys.uav_alive(settings.uav_id), timeout=TIMEOUT_S)
            return any(reply.ok is not None for reply in replies)
    except WireError:
        return False


def router_answers(settings: ZenohSettings | None = None) -> bool:
    """Whether a client session opens on the endpoints the router listens on (``settings``:
    the client's, default the environment's)."""
    settings = settings or ZenohSettings()
    router = ZenohSettings(zenoh_mode="router")
    client = settings.model_copy(
        update={"zenoh_mode": "client", "zenoh_connect": router.zenoh_listen, "zenoh_listen": []}
    )
    try:
        with open_session(client):
            return True
    except WireError:
        return False


CHECKS: dict[str, Callable[[], bool]] = {
    "router": router_answers,
    "sdl": lambda: rest_healthy(SdlSettings().sdl_port),
    "rapp": lambda: rest_healthy(RappSettings().rapp_port),
    "xapp": lambda: rest_healthy(XappSettings().xapp_port),
    "uav": uav_alive,
}
"""The check of each part of ``uavoran serve PART``, with the part's settings from the
environment."""


def served_part(cmdline: Path = Path("/proc/1/cmdline")) -> str | None:
    """The PART of ``... serve PART`` in a process's command line; None if it has none."""
    try:
        words = cmdline.read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return None
    return next((part for word, part in itertools.pairwise(words) if word == "serve"), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Check one part; 0 healthy, 1 not (or no part to check)."""
    parser = argparse.ArgumentParser(prog="python -m services.healthcheck", description=__doc__)
    parser.add_argument("part", nargs="?", choices=sorted(CHECKS), help="default: process 1's")
    part = parser.parse_args(argv).part or served_part()
    if part not in CHECKS:
        print(f"unhealthy: no part to check (process 1 serves {part!r})")
        return 1
    healthy = CHECKS[part]()
    print(f"{part}: {'healthy' if healthy else 'unhealthy'}")
    return 0 if healthy else 1


if __name__ == "__main__":
    raise SystemExit(main())
