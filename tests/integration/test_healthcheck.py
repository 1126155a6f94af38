"""``python -m services.healthcheck PART``: healthy parts exit 0, absent ones 1."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi import FastAPI, Response

from services.healthcheck import main, served_part
from services.runtime import RestServer
from services.uav_oru.app import UavAgent
from services.uav_oru.settings import UavSettings
from tests.support.loopback import client_settings, zenoh_router


def _env(monkeypatch: pytest.MonkeyPatch, **variables: object) -> None:
    for name, value in variables.items():
        monkeypatch.setenv(f"UAVORAN_{name.upper()}", str(value))


@pytest.mark.parametrize("code", [200, 503])
def test_rest_part_is_healthy_when_health_answers_200(
    code: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    app = FastAPI()
    app.get("/health")(lambda: Response(status_code=code))
    server = RestServer(app, "127.0.0.1", 0, "health-test").start()
    try:
        _env(monkeypatch, rapp_port=server.port)
        assert main(["rapp"]) == (0 if code == 200 else 1)
    finally:
        server.stop()
    assert main(["rapp"]) == 1  # nothing listens any more


def test_uav_is_healthy_while_its_liveliness_token_is_up(monkeypatch: pytest.MonkeyPatch) -> None:
    with zenoh_router() as (_router, endpoint):
        _env(monkeypatch, zenoh_mode="client", zenoh_connect=endpoint, uav_id="uav-9")
        assert main(["uav"]) == 1
        with UavAgent(client_settings(endpoint, UavSettings, uav_id="uav-9")):
            assert main(["uav"]) == 0
            _env(monkeypatch, uav_id="uav-8")
            assert main(["uav"]) == 1
        _env(monkeypatch, zenoh_listen=endpoint)
        assert main(["router"]) == 0
    assert main(["router"]) == 1


def test_without_a_part_it_checks_what_process_1_serves(tmp_path: Path) -> None:
    cmdline = tmp_path / "cmdline"
    cmdline.write_bytes(b"/usr/local/bin/python\0/usr/local/bin/uavoran\0serve\0xapp\0")
    assert served_part(cmdline) == "xapp"
    cmdline.write_bytes(b"/bin/sh\0")
    assert served_part(cmdline) is None
    assert served_part(tmp_path / "absent") is None
