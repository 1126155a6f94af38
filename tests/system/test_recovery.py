"""Faults one running system (``uavoran up``'s launcher, its UAV at 20 Hz) survives one after
another: the xApp killed in the middle of a flight, the UAV falls back to its own model and
completes the mission, its telemetry says which actions were whose; the SDL killed before the
UAV uploads its fine-tuned model, the UAV retries until the restarted SDL acknowledges, and
nothing is lost; the Zenoh router restarted, every service reconnects by itself and the next
mission passes every hop; the SDL killed or the router closed in the middle of a flight, the
SDL fetches the telemetry it missed from the UAV's cache and stores every step once (longer
outages: ``benchmarks/bench_outage.py``). Each test leaves the system whole for the next."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from services.healthcheck import url_healthy
from services.launcher import System
from tests.support.loopback import collect, wait_until
from tests.support.system import (
    FAST_STEP_MS,
    fly_through,
    has_base_model,
    post_mission,
    router_down,
    sdl_down,
    small_system,
)
from uavoran.wire import keys
from uavoran.wire.messages import MissionResult, MissionStatus, ModelArtifact, Telemetry
from uavoran.wire.query import request


@pytest.fixture(scope="module")
def running(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[System, list[str]]]:
    """One system for the module's tests, its UAV at 20 Hz, with its base model; and its log."""
    config = small_system(
        tmp_path_factory.mktemp("recovery"), UAVORAN_UAV_STEP_INTERVAL_MS=str(FAST_STEP_MS)
    )
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        assert wait_until(lambda: has_base_model(system), timeout_s=300), "\n".join(lines[-40:])
        yield system, lines


def test_the_uav_completes_its_mission_when_the_xapp_dies_mid_flight(
    running: tuple[System, list[str]],
) -> None:
    system, lines = running
    telemetry = collect(system.session, keys.uav_telemetry("uav-1"), Telemetry)
    results = collect(system.session, keys.uav_mission_result("uav-1"), MissionResult)
    mission_id = post_mission(system, "base", finetune_episodes=0)["mission_id"]

    def answered_by_the_xapp() -> int:
        return sum(
            not t.local_fallback for t in telemetry if t.mission_id == mission_id and t.step > 0
        )

    # let the xApp answer a few steps, then kill it without warning
    assert wait_until(lambda: answered_by_the_xapp() >= 5, 60)
    system.part("xapp").kill()
    assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])
    system.part("xapp").restart()  # whole again for the next test
    assert wait_until(lambda: url_healthy(system.xapp_url), timeout_s=120)

    result = results[0]
    flown = sorted((t for t in telemetry if t.mission_id == mission_id), key=lambda t: t.step)
    assert [t.step for t in flown] == list(range(result.steps + 1))
    assert result.xapp_actions >= 5 and result.local_fallback_actions > 0
    assert result.xapp_actions + result.local_fallback_actions == result.steps
    # once the xApp is gone, every later action is the UAV's own
    first_local = next(t.step for t in flown[1:] if t.local_fallback)
    assert all(t.local_fallback for t in flown if t.step > first_local)
    assert sum(t.local_fallback for t in flown[1:]) == result.local_fallback_actions


def test_uploads_are_retried_until_the_restarted_sdl_acks_them(
    running: tuple[System, list[str]],
) -> None:
    system, lines = running
    session, mark = system.session, len(lines)
    statuses = collect(session, keys.uav_mission_status("uav-1"), MissionStatus)
    results = collect(session, keys.uav_mission_result("uav-1"), MissionResult)
    accepted = post_mission(system, "env2", finetune_episodes=40)
    mission_id = accepted["mission_id"]
    # (a shared machine may be slow to get there: the timeouts are generous on purpose)
    finetuning, uploading = MissionStatus.PHASE_FINETUNING, MissionStatus.PHASE_UPLOADING
    assert wait_until(lambda: any(t.phase == finetuning for t in statuses), 300), statuses
    system.part("sdl").kill()  # a crash: no goodbye, no flush
    assert wait_until(lambda: any(t.phase == uploading for t in statuses), 300)
    assert wait_until(lambda: any("models upload failed (attempt 3" in x for x in lines[mark:]))
    assert not results  # the UAV waits for the acknowledgement before it flies
    system.part("sdl").restart()
    assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])
    result = results[0]
    # the uploaded model is the fine-tune (it flies only if it passes its gate: the
    # result's model_id is the model that flew, its parent otherwise)
    uploaded = result.finetuned_model_id
    model = request(session, keys.sdl_model(uploaded, weights=False), ModelArtifact)
    mission_url = f"{system.sdl_url}/v1/missions/{mission_id}"
    assert wait_until(lambda: httpx.get(mission_url, timeout=10).json().get("result") is not None)
    stored = httpx.get(mission_url, timeout=10)
    run = httpx.get(f"{system.sdl_url}/v1/trainings/{result.training_run_id}", timeout=10)
    assert model.parent_model_id and model.scenario == "env2"
    assert stored.status_code == 200 and stored.json()["id"] == mission_id
    assert run.status_code == 200 and run.json()["model_id"] == uploaded


def test_every_service_reconnects_after_the_router_restarts(
    running: tuple[System, list[str]],
) -> None:
    system, lines = running
    results = collect(system.session, keys.uav_mission_result("uav-1"), MissionResult)
    system.restart_router(down_s=2.0)
    # the SDL, the xApp, the rApp, the UAV and the launcher's own session reconnect
    assert wait_until(lambda: has_base_model(system), timeout_s=60)
    assert wait_until(lambda: system.alive_uavs() == ["uav-1"], timeout_s=60)
    mission_id = post_mission(system, "env2", finetune_episodes=0)["mission_id"]
    assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])
    mission_url = f"{system.rapp_url}/v1/missions/{mission_id}"
    # a base model flies: not always there
    final = ("completed", "not_reached")
    assert wait_until(lambda: httpx.get(mission_url, timeout=10).json()["status"] in final, 60)
    stored = httpx.get(f"{system.sdl_url}/v1/missions/{mission_id}", timeout=10).json()
    assert not system.dead_parts()
    assert results[0].xapp_actions > 0  # the xApp's queryable is routed again
    assert stored["id"] == mission_id  # the SDL's subscription is back


@pytest.mark.parametrize("fault, down_s", [("sdl", 3.0), ("router", 2.0)])
def test_no_telemetry_is_lost_when_the_sdl_or_the_router_is_down(
    running: tuple[System, list[str]], fault: str, down_s: float
) -> None:
    system, lines = running
    make = sdl_down if fault == "sdl" else router_down
    flight = fly_through(system, make(down_s), lines)
    print(f"{fault} down {down_s:.0f} s: {flight.sent} sent, {len(flight.stored)} stored")
    assert flight.stored == list(range(flight.sent)), "\n".join(lines[-40:])  # each once
    assert flight.health["telemetry"]["missing_steps"] == 0
