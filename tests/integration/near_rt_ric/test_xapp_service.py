"""``python -m services.near_rt_ric`` (what ``uavoran serve xapp`` runs) as a process:
configured by the environment, answering over Zenoh and REST, stopping cleanly on SIGTERM;
and a start that fails releases what it opened."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys

import httpx
import pytest

from services.healthcheck import url_healthy
from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from services.shared_data_layer.app import SharedDataLayer
from tests.support.loopback import client_settings, free_endpoint, wait_until
from tests.support.models import observations, saved_model
from tests.support.xapp import ask, publish, xapp_answers
from uavoran.wire.session import open_session


def test_service_process_serves_and_stops_on_sigterm(
    sdl: SharedDataLayer, router_endpoint: str
) -> None:
    port = int(free_endpoint().rsplit(":", 1)[1])
    env = {**os.environ, "UAVORAN_ZENOH_CONNECT": router_endpoint, "UAVORAN_XAPP_PORT": str(port)}
    process = subprocess.Popen(
        [sys.executable, "-m", "services.near_rt_ric"], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        with open_session(client_settings(router_endpoint)) as client:
            assert wait_until(lambda: xapp_answers(client), timeout_s=60)
            model = saved_model(seed=1)
            publish(client, model)
            assert ask(client, observations(1)[0]).model_id == model.model_id
        # (Zenoh answers before the REST server has bound its port)
        assert wait_until(lambda: url_healthy(f"http://127.0.0.1:{port}"), timeout_s=30)
        health = httpx.get(f"http://127.0.0.1:{port}/health", timeout=30).json()
        assert health["ready"] and health["latest"] == {"base": model.model_id}
    finally:
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    assert "near-RT RIC xApp up" in stderr and "near-RT RIC xApp stopped" in stderr


# uvicorn ends its thread with SystemExit(3) when it cannot bind; RestServer reports that as a
# RuntimeError, and pytest would warn about the thread's exit.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_failed_start_releases_what_it_opened(router_endpoint: str) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        xapp = NearRtRic(client_settings(router_endpoint, XappSettings, xapp_port=port))
        with pytest.raises(RuntimeError, match="could not start"):
            xapp.start()
    with pytest.raises(RuntimeError, match="not started"):
        _ = xapp.actions
    with open_session(client_settings(router_endpoint)) as client:
        assert not xapp_answers(client)  # the queryable went with the session
