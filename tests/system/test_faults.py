"""Faults with real processes (``uavoran up``'s launcher): the xApp killed in the middle of a
flight, the UAV falls back to its own model and completes the mission, its telemetry says
which actions were whose; the SDL killed before the UAV uploads its fine-tuned model, the UAV
retries until the restarted SDL acknowledges, and nothing is lost; the Zenoh router
restarted, every service reconnects by itself and the next mission passes every hop; the SDL
killed or the router closed in the middle of a flight, the SDL fetches the telemetry it
missed from the UAV's cache and stores every step once."""

from __future__ import annotations

import time
from collections.abc import Callable

import httpx
import pytest

from services.healthcheck import url_healthy
from services.launcher import System, SystemConfig
from tests.support.loopback import collect, wait_until
from uavoran.wire import keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import MissionResult, MissionStatus, ModelArtifact, Telemetry
from uavoran.wire.query import request


def small_system(data_dir, **env: str) -> SystemConfig:
    """One UAV, free ports, a tiny bootstrap training; ``env``: more UAVORAN_* settings."""
    return SystemConfig(
        uavs=1,
        data_dir=data_dir,
        zenoh_port=0,
        rapp_port=0,
        xapp_port=0,
        sdl_port=0,
        bootstrap_episodes=24,
        extra_env=env,
    )


def test_the_uav_completes_its_mission_when_the_xapp_dies_mid_flight(tmp_path) -> None:
    config = small_system(
        tmp_path, UAVORAN_UAV_STEP_INTERVAL_MS="20", UAVORAN_UAV_ACTION_DEADLINE_MS="50"
    )
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        session = system.session
        assert wait_until(lambda: _has_base_model(session), timeout_s=300), "\n".join(lines[-40:])
        telemetry = collect(session, keys.uav_telemetry("uav-1"), Telemetry)
        results = collect(session, keys.uav_mission_result("uav-1"), MissionResult)
        _post_mission(system, "base", finetune_episodes=0)
        # let the xApp answer a few steps, then kill it without warning
        assert wait_until(lambda: sum(not t.local_fallback for t in telemetry[1:]) >= 5, 60)
        system.part("xapp").kill()
        assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])

    result = results[0]
    flown = sorted(telemetry, key=lambda t: t.step)
    assert [t.step for t in flown] == list(range(result.steps + 1))
    assert result.xapp_actions >= 5 and result.local_fallback_actions > 0
    assert result.xapp_actions + result.local_fallback_actions == result.steps
    # once the xApp is gone, every later action is the UAV's own
    first_local = next(t.step for t in flown[1:] if t.local_fallback)
    assert all(t.local_fallback for t in flown if t.step > first_local)
    assert sum(t.local_fallback for t in flown[1:]) == result.local_fallback_actions


def test_uploads_are_retried_until_the_restarted_sdl_acks_them(tmp_path) -> None:
    lines: list[str] = []
    with System(small_system(tmp_path), out=lines.append) as system:
        session = system.session
        assert wait_until(lambda: _has_base_model(session), timeout_s=300), "\n".join(lines[-40:])
        statuses = collect(session, keys.uav_mission_status("uav-1"), MissionStatus)
        results = collect(session, keys.uav_mission_result("uav-1"), MissionResult)
        accepted = _post_mission(system, "env2", finetune_episodes=40)
        mission_id = accepted["mission_id"]
        # (a shared machine may be slow to get there: the timeouts are generous on purpose)
        finetuning, uploading = MissionStatus.PHASE_FINETUNING, MissionStatus.PHASE_UPLOADING
        assert wait_until(lambda: any(t.phase == finetuning for t in statuses), 300), statuses
        system.part("sdl").kill()  # a crash: no goodbye, no flush
        assert wait_until(lambda: any(t.phase == uploading for t in statuses), 300)
        assert wait_until(lambda: any("models upload failed (attempt 3" in line for line in lines))
        assert not results  # the UAV waits for the acknowledgement before it flies
        system.part("sdl").restart()
        assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])
        result = results[0]
        # the uploaded model is the fine-tune (it flies only if it passes its gate: the
        # result's model_id is the model that flew, its parent otherwise)
        uploaded = result.finetuned_model_id
        model = request(session, keys.sdl_model(uploaded, weights=False), ModelArtifact)
        stored = httpx.get(f"{system.sdl_url}/v1/missions/{mission_id}", timeout=10)
        assert wait_until(
            lambda: (
                httpx.get(f"{system.sdl_url}/v1/missions/{mission_id}", timeout=10)
                .json()
                .get("result")
                is not None
            )
        )
        run = httpx.get(f"{system.sdl_url}/v1/trainings/{result.training_run_id}", timeout=10)
    assert model.parent_model_id and model.scenario == "env2"
    assert stored.status_code == 200 and stored.json()["id"] == mission_id
    assert run.status_code == 200 and run.json()["model_id"] == uploaded


def test_every_service_reconnects_after_the_router_restarts(tmp_path) -> None:
    lines: list[str] = []
    with System(small_system(tmp_path), out=lines.append) as system:
        session = system.session
        assert wait_until(lambda: _has_base_model(session), timeout_s=300), "\n".join(lines[-40:])
        results = collect(session, keys.uav_mission_result("uav-1"), MissionResult)
        system.restart_router(down_s=2.0)
        # the SDL, the xApp, the rApp, the UAV and the launcher's own session reconnect
        assert wait_until(lambda: _has_base_model(session), timeout_s=60)
        assert wait_until(lambda: system.alive_uavs() == ["uav-1"], timeout_s=60)
        accepted = _post_mission(system, "env2", finetune_episodes=0)
        mission_id = accepted["mission_id"]
        assert wait_until(lambda: bool(results), timeout_s=120), "\n".join(lines[-40:])
        assert wait_until(
            lambda: (
                httpx.get(f"{system.rapp_url}/v1/missions/{mission_id}", timeout=10).json()[
                    "status"
                ]
                in ("completed", "not_reached")  # a base model flies: not always there
            ),
            timeout_s=60,
        )
        stored = httpx.get(f"{system.sdl_url}/v1/missions/{mission_id}", timeout=10).json()
        assert not system.dead_parts()
    result = results[0]
    assert result.xapp_actions > 0  # the xApp's queryable is routed again
    assert stored["id"] == mission_id  # the SDL's subscription is back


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


FAST_STEP_MS = 50
"""A step of the fault tests' flights: 20 Hz, so the 600-sample cache holds 30 s (an outage
of 30 s and its restart need the 60 s it holds at 10 Hz, :data:`CACHE_RATE_STEP_MS`)."""
CACHE_RATE_STEP_MS = 100
"""10 Hz, the rate the telemetry cache is sized for."""


def _telemetry_through(
    tmp_path, fault: Callable[[System], None], step_ms: int = FAST_STEP_MS, **env: str
) -> tuple[int, list[int], dict, list[str]]:
    """Fly one mission, a step every ``step_ms``, ``fault`` the system after 20 steps; the
    samples sent (steps + 1, from the stored result), the steps the SDL stored, its /health
    and the log."""
    config = small_system(tmp_path, UAVORAN_UAV_STEP_INTERVAL_MS=str(step_ms), **env)
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        session = system.session
        assert wait_until(lambda: _has_base_model(session), timeout_s=300), "\n".join(lines[-40:])
        telemetry = collect(session, keys.uav_telemetry("uav-1"), Telemetry)
        mission_id = _post_mission(system, "base", finetune_episodes=0)["mission_id"]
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

        def all_stored() -> bool:
            nonlocal stored
            try:
                points = httpx.get(f"{mission_url}/telemetry", timeout=10).json()
                stored = [p["step"] for p in points]
            except (httpx.HTTPError, ValueError, TypeError):
                return False
            return len(stored) == sent

        wait_until(all_stored, timeout_s=30)
        health = httpx.get(f"{system.sdl_url}/health", timeout=10).json()
    return sent, stored, health, lines


def _sdl_down(down_s: float) -> Callable[[System], None]:
    def fault(system: System) -> None:
        system.part("sdl").kill()  # a crash: its queued telemetry is lost with it
        time.sleep(down_s)
        system.part("sdl").restart()

    return fault


def _router_down(down_s: float) -> Callable[[System], None]:
    return lambda system: system.restart_router(down_s=down_s)


@pytest.mark.parametrize(
    "fault, down_s, step_ms",
    [
        ("sdl", 3.0, FAST_STEP_MS),
        pytest.param("sdl", 30.0, CACHE_RATE_STEP_MS, marks=pytest.mark.slow),
        ("router", 2.0, FAST_STEP_MS),
        pytest.param("router", 20.0, FAST_STEP_MS, marks=pytest.mark.slow),
    ],
)
def test_no_telemetry_is_lost_when_the_sdl_or_the_router_is_down(
    tmp_path, fault: str, down_s: float, step_ms: int
) -> None:
    make = _sdl_down if fault == "sdl" else _router_down
    sent, stored, health, lines = _telemetry_through(tmp_path, make(down_s), step_ms)
    print(f"{fault} down {down_s:.0f} s: {sent} sent, {len(stored)} stored, {health['telemetry']}")
    assert stored == list(range(sent)), "\n".join(lines[-40:])  # each step once, none lost
    assert health["telemetry"]["missing_steps"] == 0


def test_telemetry_lost_past_the_cache_is_counted(tmp_path) -> None:
    # a 50-sample cache (2.5 s at 20 Hz) and the SDL down 10 s: the steps past it are lost
    sent, stored, health, lines = _telemetry_through(
        tmp_path, _sdl_down(10.0), UAVORAN_UAV_TELEMETRY_CACHE_SAMPLES="50"
    )
    lost = sent - len(stored)
    print(f"sdl down 10 s, cache 50: {sent} sent, {len(stored)} stored, {health['telemetry']}")
    assert lost > 0 and len(set(stored)) == len(stored)
    assert health["telemetry"]["missing_steps"] == lost, "\n".join(lines[-40:])
    assert any("missing" in line and "steps" in line for line in lines)


def _post_mission(system: System, scenario: str, finetune_episodes: int) -> dict:
    """Ask the rApp (with the system's token) for a mission of uav-1; its 202 answer."""
    response = httpx.post(
        f"{system.rapp_url}/v1/missions",
        headers=system.auth_headers,
        json={"uav_id": "uav-1", "scenario": scenario, "finetune_episodes": finetune_episodes},
        timeout=30,
    )
    assert response.status_code == 202, response.text
    return response.json()


def _jobs(url: str) -> list[dict]:
    try:
        return httpx.get(url, timeout=5).json()["trainings"]
    except (httpx.HTTPError, ValueError, KeyError):
        return []


def _has_base_model(session) -> bool:
    try:
        request(session, keys.sdl_model_latest("base", weights=False), ModelArtifact, timeout_s=2)
    except WireError:
        return False
    return True
