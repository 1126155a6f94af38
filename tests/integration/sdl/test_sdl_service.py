"""``python -m services.shared_data_layer`` (what ``uavoran serve sdl`` runs) as a process:
configured by the environment, serving Zenoh and REST, stopping cleanly on SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx

from services.healthcheck import url_healthy
from tests.support import factories
from tests.support.databases import reachable
from tests.support.loopback import client_settings, free_endpoint, wait_until
from uavoran.wire import keys
from uavoran.wire.query import upload
from uavoran.wire.session import open_session


def test_service_process_serves_and_stops_on_sigterm(router_endpoint: str, tmp_path: Path) -> None:
    port = int(free_endpoint().rsplit(":", 1)[1])
    env = {
        **os.environ,
        "UAVORAN_ZENOH_CONNECT": router_endpoint,
        "UAVORAN_DATA_DIR": str(tmp_path),
        "UAVORAN_SDL_PORT": str(port),
    }
    env.pop("UAVORAN_DATABASE_URL", None)
    process = subprocess.Popen(
        [sys.executable, "-m", "services.shared_data_layer"],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with open_session(client_settings(router_endpoint)) as client:
            assert wait_until(lambda: reachable(client), timeout_s=30)
            ack = upload(client, keys.UploadKind.MODELS, factories.artifact("m-proc"))
        # (Zenoh answers before the REST server has bound its port)
        assert wait_until(lambda: url_healthy(f"http://127.0.0.1:{port}"), timeout_s=30)
        health = httpx.get(f"http://127.0.0.1:{port}/health").json()
        assert health["database"] == "sqlite"
        models = httpx.get(f"http://127.0.0.1:{port}/v1/models").json()
        assert [m["id"] for m in models] == [ack.id]
    finally:
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=30)
    assert process.returncode == 0, stderr
    assert "shared data layer up" in stderr and "shared data layer stopped" in stderr
    assert (tmp_path / "sdl.sqlite3").is_file()  # the default database in the data directory
