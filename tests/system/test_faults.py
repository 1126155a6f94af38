"""Faults with real processes: the xApp killed in the middle of a flight. The UAV falls back
to its own model, completes the mission, and its telemetry says which actions were whose."""

from __future__ import annotations

import signal

import httpx

from services.launcher import System, SystemConfig
from tests.unit.wire.loopback import wait_until
from uavoran.wire import codec, keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import MissionResult, ModelArtifact, Telemetry
from uavoran.wire.query import request


def test_the_uav_completes_its_mission_when_the_xapp_dies_mid_flight(tmp_path) -> None:
    config = SystemConfig(
        uavs=1,
        data_dir=tmp_path,
        zenoh_port=0,
        rapp_port=0,
        xapp_port=0,
        sdl_port=0,
        bootstrap_episodes=24,
        extra_env={"UAVORAN_UAV_STEP_INTERVAL_MS": "20", "UAVORAN_UAV_ACTION_DEADLINE_MS": "50"},
    )
    lines: list[str] = []
    with System(config, out=lines.append) as system:
        session = system.session
        assert wait_until(lambda: _has_base_model(session), timeout_s=300), "\n".join(lines[-40:])
        telemetry: list[Telemetry] = []
        results: list[MissionResult] = []
        session.declare_subscriber(
            keys.uav_telemetry("uav-1"),
            lambda s: telemetry.append(codec.decode(Telemetry, s.payload, s.encoding)),
        )
        session.declare_subscriber(
            keys.uav_mission_result("uav-1"),
            lambda s: results.append(codec.decode(MissionResult, s.payload, s.encoding)),
        )
        response = httpx.post(
            f"{system.rapp_url}/v1/missions",
            json={"uav_id": "uav-1", "scenario": "base", "finetune_episodes": 0},
            timeout=30,
        )
        assert response.status_code == 202, response.text
        # let the xApp answer a few steps, then kill it without warning
        assert wait_until(lambda: sum(not t.local_fallback for t in telemetry[1:]) >= 5, 60)
        xapp = next(part for part in system.parts if part.name == "xapp")
        xapp.process.send_signal(signal.SIGKILL)
        xapp.process.wait()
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


def _has_base_model(session) -> bool:
    try:
        request(session, keys.sdl_model_latest("base", weights=False), ModelArtifact, timeout_s=2)
    except WireError:
        return False
    return True
