"""``python -m services.non_rt_ric`` (what ``uavoran serve rapp`` runs) as a process:
configured by the environment, healthy against a real SDL, stopping cleanly on SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx

from services.healthcheck import url_healthy
from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from tests.support.databases import reachable
from tests.support.loopback import client_settings, free_endpoint, wait_until, zenoh_router
from uavoran.wire.session import open_session


def test_service_process_serves_and_stops_on_sigterm(tmp_path: Path) -> None:
    port = int(free_endpoint().rsplit(":", 1)[1])
    url = f"http://127.0.0.1:{port}"
    with zenoh_router() as (_router, endpoint):
        settings = client_settings(endpoint, SdlSettings, data_dir=tmp_path)
        with SharedDataLayer(settings, rest=False), open_session(settings) as client:
            assert wait_until(lambda: reachable(client))
            env = {
                **os.environ,
                "UAVORAN_ZENOH_CONNECT": endpoint,
                "UAVORAN_RAPP_PORT": str(port),
                "UAVORAN_RAPP_BOOTSTRAP": "false",
            }
            process = subprocess.Popen(
                [sys.executable, "-m", "services.non_rt_ric"], env=env, stderr=subprocess.PIPE
            )
            try:
                assert wait_until(lambda: url_healthy(url), timeout_s=60)
                assert httpx.get(f"{url}/v1/trainings").json() == {"trainings": []}
            finally:
                process.send_signal(signal.SIGTERM)
                _, stderr = process.communicate(timeout=60)
    log = stderr.decode()
    assert process.returncode == 0, log
    assert "non-RT RIC rApp up" in log and "non-RT RIC rApp stopped" in log
