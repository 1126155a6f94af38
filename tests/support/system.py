"""The whole system as ``uavoran up`` runs it, small, for the system tests and the outage
benchmark: one UAV, free ports, a tiny bootstrap; a mission asked of the rApp; and one
flight through a fault, with what the SDL stored of its telemetry."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import httpx

from services.launcher import System, SystemConfig
from tests.support.loopback import collect, wait_until
from uavoran.wire import keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ModelArtifact, Telemetry
from uavoran.wire.query import request

FAST_STEP_MS = 50
"""A flight step of the outage tests: 20 Hz, so the UAV's 600-sample cache holds 30 s."""
CACHE_RATE_STEP_MS = 100
"""10 Hz, the rate the telemetry cache is sized for (60 s): for outages near 30 s."""


def small_system(data_dir: Path, **env: str) -> SystemConfig:
    """One UAV, free ports, a tiny bootstrap training of ``base`` (the root these tests fly
    from; what they measure is the wire, not the model); ``env``: more UAVORAN_* settings."""
    return SystemConfig(
        uavs=1,
        data_dir=data_dir,
        zenoh_port=0,
        rapp_port=0,
        xapp_port=0,
        sdl_port=0,
        bootstrap_root="base",
        bootstrap_episodes=24,
        extra_env=env,
    )


def has_base_model(system: System) -> bool:
    """Whether the SDL answers the latest ``base`` model over Zenoh."""
    assert system.session is not None
    try:
        selector = keys.sdl_model_latest("base", weights=False)
        request(system.session, selector, ModelArtifact, timeout_s=2)
    except WireError:
        return False
    return True


def post_mission(system: System, scenario: str, finetune_episodes: int) -> dict:
    """Ask the rApp (with the system's token) for a mission of uav-1; its 202 answer."""
    response = httpx.post(
        f"{system.rapp_url}/v1/missions",
        headers=system.auth_headers,
        json={"uav_id": "uav-1", "scenario": scenario, "finetune_episodes": finetune_episodes},
        timeout=30,
    )
    assert response.status_code == 202, response.text
    return response.json()


def sdl_down(down_s: float) -> Callable[[System], None]:
    """The fault: the SDL SIGKILLed (its queued telemetry dies with it), back ``down_s`` later."""

    def fault(system: System) -> None:
        system.part("sdl").kill()
        time.sleep(down_s)
        system.part("sdl").restart()

    return fault


def router_down(down_s: float) -> Callable[[System], None]:
    """The fault: the Zenoh router closed for ``down_s`` [s]."""
    return lambda system: system.restart_router(down_s=down_s)


@dataclass
class Flight:
    """One flight through a fault: what the UAV sent, what the SDL stored, its /health."""

    sent: int
    stored: list[int]
    health: dict

    @property
    def lost(self) -> int:
        """Samples sent and not stored."""
        return self.sent - len(self.stored)


def fly_through(system: System, fault: Callable[[System], None], lines: list[str]) -> Flight:
    """Fly one mission on ``base`` and ``fault`` the system after 20 steps; the samples sent
    (steps + 1, from the stored result), the steps the SDL stored and its /health."""
    assert wait_until(lambda: has_base_model(system), timeout_s=300), "\n".join(lines[-40:])
    assert system.session is not None
    telemetry = collect(system.session, keys.uav_telemetry("uav-1"), Telemetry)
    mission_id = post_mission(system, "base", finetune_episodes=0)["mission_id"]
    assert wait_until(lambda: len(telemetry) >= 20, timeout_s=120), "\n".join(lines[-40:])
    fault(system)
    mission_url = f"{system.sdl_url}/v1/missions/{mission_id}"
    result: dict = {}

    def stored_result() -> bool:
        nonlocal result
        try:
            result = httpx.get(mission_url, timeout=10).json().get("result") or {}
        except (httpx.HTTPError, ValueError):
            return False
        return bool(result)

    # (the UAV uploads its result until the SDL acks it)
    assert wait_until(stored_result, timeout_s=180), "\n".join(lines[-40:])
    sent = result["steps"] + 1
    stored: list[int] = []
    health: dict = {}

    def accounted_for() -> bool:
        """Every step sent is stored, or counted missing by the SDL."""
        nonlocal stored, health
        try:
            points = httpx.get(f"{mission_url}/telemetry", timeout=10).json()
            stored = [p["step"] for p in points]
            health = httpx.get(f"{system.sdl_url}/health", timeout=10).json()
        except (httpx.HTTPError, ValueError, TypeError):
            return False
        return len(stored) + health["telemetry"]["missing_steps"] >= sent

    wait_until(accounted_for, timeout_s=30)
    return Flight(sent, stored, health)
