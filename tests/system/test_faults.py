"""Faults that need a system of their own (``uavoran up``'s launcher): the rApp killed in the
middle of a training lists the job failed after its restart and bootstraps again; an outage
longer than the UAV's telemetry cache loses the samples past it and the SDL counts them. The
faults one system survives one after another are ``test_recovery.py``."""

from __future__ import annotations

import httpx

from services.healthcheck import url_healthy
from services.launcher import System
from tests.support.loopback import wait_until
from tests.support.system import (
    FAST_STEP_MS,
    fly_through,
    sdl_down,
    small_system,
)


def test_a_training_the_killed_rapp_was_running_is_listed_failed_after_its_restart(
    tmp_path,
) -> None:
    config = small_system(tmp_path)
    config.bootstrap_episodes = 5000  # long enough to be killed in the middle
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        trainings = f"{system.rapp_url}/v1/trainings"
        assert wait_until(
            lambda: any(j["status"] == "running" for j in _jobs(trainings)), timeout_s=120
        )
        [lost] = _jobs(trainings)
        system.part("rapp").kill()
        system.part("rapp").restart()
        back = wait_until(lambda: url_healthy(system.rapp_url), timeout_s=120)
        assert back, "\n".join(lines[-30:])
        jobs = {j["id"]: j for j in _jobs(trainings)}
    assert jobs[lost["id"]]["status"] == "failed"
    assert "lost: the rApp stopped while the job was running" in jobs[lost["id"]]["error"]
    # the registry is still empty, so the restarted rApp bootstraps again
    assert any(j["id"] != lost["id"] and j["origin"] == "bootstrap" for j in jobs.values())


def test_telemetry_past_the_cache_is_counted_then_delivered_from_the_outbox(tmp_path) -> None:
    # a 50-sample cache (2.5 s at 20 Hz) and the SDL down 10 s: the steps past the cache are
    # noted missing (counted, logged), then delivered by the UAV's outbox when it lands
    config = small_system(
        tmp_path,
        UAVORAN_UAV_STEP_INTERVAL_MS=str(FAST_STEP_MS),
        UAVORAN_UAV_TELEMETRY_CACHE_SAMPLES="50",
    )
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        flight = fly_through(system, sdl_down(10.0), lines)
    telemetry = flight.health["telemetry"]
    print(
        f"sdl down 10 s, cache 50: {flight.sent} sent, {len(flight.stored)} stored, "
        f"{telemetry['missing_steps']} noted missing, {telemetry['recovered']} recovered"
    )
    assert flight.lost == 0 and len(set(flight.stored)) == len(flight.stored)
    assert telemetry["missing_steps"] > 0, "\n".join(lines[-40:])  # the cache lost them
    assert telemetry["uploaded"] == flight.sent  # the outbox's batch: the whole flight
    assert telemetry["recovered"] >= telemetry["missing_steps"]  # each one it noted came
    assert any("missing" in line and "steps" in line for line in lines)


def _jobs(url: str) -> list[dict]:
    try:
        return httpx.get(url, timeout=5).json()["trainings"]
    except (httpx.HTTPError, ValueError, KeyError):
        return []
