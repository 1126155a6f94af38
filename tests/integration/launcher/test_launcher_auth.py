"""``uavoran up``'s launcher with Zenoh user/password authentication (UAVORAN_ZENOH_USER and
UAVORAN_ZENOH_PASSWORD set: the operator's credentials): the embedded router requires them,
every part (SDL, xApp, rApp, UAV agent) logs in with a user and password of its own and the
router's access control holds it to its role, so a whole mission passes while a UAV's
credential cannot forge another UAV's telemetry, a model announcement or a mission; a client
without credentials is refused; half a configuration is refused before anything starts."""

from __future__ import annotations

import stat
from pathlib import Path

import httpx
import pytest

from services.launcher import ZENOH_ACCESS_FILE, ZENOH_USERS_FILE, System, zenoh_credentials
from tests.support.loopback import wait_until
from tests.support.system import has_base_model, post_mission, small_system
from uavoran.errors import UserError
from uavoran.wire import codec, keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Mission, ModelRegistered, Telemetry
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings


def test_credentials_are_both_or_none(tmp_path: Path) -> None:
    assert zenoh_credentials(ZenohSettings()) is None
    credentials = zenoh_credentials(ZenohSettings(zenoh_user="u", zenoh_password="p"))
    assert credentials is not None
    assert (credentials[0], credentials[1].get_secret_value()) == ("u", "p")
    for half in (
        {"zenoh_user": "u"},
        {"zenoh_password": "p"},
        {"zenoh_auth_dictionary_file": tmp_path / "users.txt"},
    ):
        with pytest.raises(UserError, match="needs both"):
            zenoh_credentials(ZenohSettings(**half))


def test_up_gives_each_part_its_own_user_and_the_router_holds_each_to_its_role(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("UAVORAN_ZENOH_USER", "uavoran")
    monkeypatch.setenv("UAVORAN_ZENOH_PASSWORD", "launcher-secret")
    lines: list[str] = []
    with System(small_system(tmp_path), out=lines.append) as system:  # up over Zenoh
        assert system.zenoh_user == "uavoran"
        assert system.alive_uavs() == ["uav-1"]
        dictionary = tmp_path / ZENOH_USERS_FILE
        users = dict(line.split(":", 1) for line in dictionary.read_text().splitlines())
        assert set(users) == {"uavoran", "sdl", "rapp", "xapp", "uav-1"}
        assert users["uavoran"] == "launcher-secret" and len(set(users.values())) == 5
        for path in (dictionary, tmp_path / ZENOH_ACCESS_FILE):
            assert stat.S_IMODE(path.stat().st_mode) == 0o600
        endpoint = [system.zenoh_endpoint]
        with pytest.raises(WireError, match="cannot open"):
            open_session(
                ZenohSettings(zenoh_connect=endpoint, zenoh_user=None, zenoh_password=None)
            )
        with pytest.raises(WireError, match="cannot open"):
            open_session(ZenohSettings(zenoh_connect=endpoint, zenoh_password="wrong"))

        # a mission passes every hop, each part under its role's rules
        assert wait_until(lambda: has_base_model(system), timeout_s=240)
        mission = post_mission(system, "env1", 8)
        url = f"{system.sdl_url}/v1/missions/{mission['mission_id']}"
        stored = lambda: httpx.get(url, timeout=5).json().get("result")  # noqa: E731
        assert wait_until(stored, timeout_s=240), "\n".join(lines[-30:])
        result = stored()
        assert result["xapp_actions"] > 0 and result["finetuned_model_id"]

        # uav-1's credential in the wrong hands: its own telemetry passes, nothing else
        rogue = open_session(
            ZenohSettings(zenoh_connect=endpoint, zenoh_user="uav-1", zenoh_password=users["uav-1"])
        )
        try:
            codec.put(rogue, keys.uav_telemetry("uav-2"), _sample("uav-2", "forged"))
            codec.put(rogue, keys.registry_events(), ModelRegistered(model_id="m-forged"))
            forged = Mission(mission_id="x-forged", uav_id="uav-1", scenario="env1")
            codec.put(rogue, keys.uav_mission("uav-1"), forged)
            codec.put(rogue, keys.uav_telemetry("uav-1"), _sample("uav-1", "own"))
            own = f"{system.sdl_url}/v1/missions/own/telemetry"
            assert wait_until(lambda: httpx.get(own, timeout=5).status_code == 200)
        finally:
            rogue.close()
        for forged_url in ("forged/telemetry", "x-forged"):
            response = httpx.get(f"{system.sdl_url}/v1/missions/{forged_url}", timeout=5)
            assert response.status_code == 404, forged_url
    output = "\n".join(lines)
    assert "m-forged" not in output and "x-forged" not in output  # no part saw them
    assert "launcher-secret" not in output and users["uav-1"] not in output


def _sample(uav_id: str, mission_id: str) -> Telemetry:
    return Telemetry(uav_id=uav_id, mission_id=mission_id, step=0, altitude_m=100.0)
