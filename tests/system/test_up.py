"""``uavoran up`` as a user runs it: a separate process with 3 UAV agents; 3 concurrent
missions requested over REST complete, each flown with the xApp's actions; Ctrl-C stops
every part."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading

import httpx
import pytest

from services.launcher import free_port
from services.non_rt_ric.settings import RappSettings
from services.runtime import api_token
from tests.support.loopback import wait_until
from uavoran.model.generalist import shipped_scenario
from uavoran.wire import codec, keys
from uavoran.wire.messages import MissionResult, MissionStatus
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings


@pytest.fixture
def system(tmp_path):
    """``uavoran up --uavs 3`` on free ports (the rApp registers the shipped generalist as
    the root of missions); yields its ports and output lines; SIGINT at the end, which must
    stop it cleanly."""
    ports = {name: free_port() for name in ("zenoh", "rapp", "xapp", "sdl")}
    ports["data_dir"] = tmp_path
    command = [
        sys.executable,
        "-c",
        "from services.cli import main; raise SystemExit(main())",
        "up",
        "--json",
        "--uavs",
        "3",
        "--data-dir",
        str(tmp_path),
        *(
            arg
            for name in ("zenoh", "rapp", "xapp", "sdl")
            for arg in (f"--{name}-port", str(ports[name]))
        ),
    ]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "UAVORAN_LOG_LEVEL": "INFO"},
    )
    lines: list[str] = []
    relay = threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True)
    relay.start()
    try:
        yield ports, lines
    finally:
        process.send_signal(signal.SIGINT)
        try:
            code = process.wait(60)
        except subprocess.TimeoutExpired:
            process.kill()
            raise
        relay.join(5)
        assert code == 0, "".join(lines[-50:])
        assert any("system stopped" in line for line in lines)


def test_up_runs_three_concurrent_missions(system) -> None:
    ports, lines = system
    data_dir = ports["data_dir"]
    rapp = f"http://127.0.0.1:{ports['rapp']}"
    assert wait_until(lambda: any(line.startswith('{"event": "up"') for line in lines), 180), (
        "".join(lines[-50:])
    )
    up = json.loads(next(line for line in lines if line.startswith('{"event": "up"')))
    assert up["rapp_url"] == f"http://127.0.0.1:{ports['rapp']}" and len(up["uavs"]) == 3
    assert up["api_token"] == api_token(RappSettings(data_dir=data_dir))
    session = open_session(
        ZenohSettings(zenoh_mode="client", zenoh_connect=[f"tcp/127.0.0.1:{ports['zenoh']}"])
    )
    results: dict[str, MissionResult] = {}
    failed: dict[str, str] = {}

    def on_result(sample) -> None:
        result = codec.decode(MissionResult, sample.payload, sample.encoding)
        results[result.mission_id] = result

    def on_status(sample) -> None:
        status = codec.decode(MissionStatus, sample.payload, sample.encoding)
        if status.phase == MissionStatus.PHASE_FAILED:
            failed[status.mission_id] = status.detail

    session.declare_subscriber(keys.uav_mission_result(keys.ANY), on_result)
    session.declare_subscriber(keys.uav_mission_status(keys.ANY), on_status)
    try:
        # the rApp registers the generalist on its first start; missions fly from it
        assert wait_until(lambda: _root_model(rapp), timeout_s=300), "".join(lines[-50:])
        missions = {}
        token = api_token(RappSettings(data_dir=data_dir))
        assert any(token in line for line in lines)  # `uavoran up` prints it
        unauthorised = httpx.post(f"{rapp}/v1/missions", json={"uav_id": "uav-1"}, timeout=30)
        assert unauthorised.status_code == 401
        for i in (1, 2, 3):
            response = httpx.post(
                f"{rapp}/v1/missions",
                json={"uav_id": f"uav-{i}", "scenario": "env2", "finetune_episodes": 16},
                headers={"Authorization": f"Bearer {token}"},
                timeout=30,
            )
            assert response.status_code == 202, response.text
            missions[response.json()["mission_id"]] = f"uav-{i}"
        assert wait_until(lambda: set(results) >= set(missions), timeout_s=600), "".join(
            lines[-80:]
        )
    finally:
        session.close()
    for mission_id, uav_id in missions.items():
        result = results[mission_id]
        assert result.uav_id == uav_id and result.steps > 0
        assert result.xapp_actions > 0, "the xApp never answered"
        assert result.xapp_actions + result.local_fallback_actions == result.steps
        state = httpx.get(f"{rapp}/v1/missions/{mission_id}", timeout=10).json()
        assert state["status"] == ("completed" if result.reached else "not_reached")


def _root_model(rapp: str) -> bool:
    try:
        scenario = shipped_scenario()
        response = httpx.get(f"{rapp}/v1/models", params={"scenario": scenario}, timeout=5)
    except httpx.HTTPError:
        return False
    if response.status_code != 200:
        return False
    body = response.json()
    models = body.get("models", body) if isinstance(body, dict) else body
    return bool(models)
