"""``uavoran up``'s launcher with Zenoh user/password authentication (UAVORAN_ZENOH_USER and
UAVORAN_ZENOH_PASSWORD set): the embedded router requires them, every part (SDL, xApp, rApp,
UAV agent, the launcher's own session) connects with them, a client without them is refused;
half a configuration is refused before anything starts."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from services.launcher import ZENOH_USERS_FILE, System, SystemConfig, zenoh_credentials
from uavoran.errors import UserError
from uavoran.wire.errors import WireError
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


def test_up_with_authentication(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UAVORAN_ZENOH_USER", "uavoran")
    monkeypatch.setenv("UAVORAN_ZENOH_PASSWORD", "launcher-secret")
    ports = {"zenoh_port": 0, "rapp_port": 0, "xapp_port": 0, "sdl_port": 0}
    config = SystemConfig(uavs=1, data_dir=tmp_path, bootstrap=False, **ports)
    lines: list[str] = []
    with System(config, out=lines.append) as system:  # every part came up over Zenoh
        assert system.zenoh_user == "uavoran"
        assert system.alive_uavs() == ["uav-1"]
        dictionary = tmp_path / ZENOH_USERS_FILE
        assert dictionary.read_text() == "uavoran:launcher-secret\n"
        assert stat.S_IMODE(dictionary.stat().st_mode) == 0o600
        endpoint = [system.zenoh_endpoint]
        with pytest.raises(WireError, match="cannot open"):
            open_session(
                ZenohSettings(zenoh_connect=endpoint, zenoh_user=None, zenoh_password=None)
            )
        with pytest.raises(WireError, match="cannot open"):
            open_session(ZenohSettings(zenoh_connect=endpoint, zenoh_password="wrong"))
        with open_session(ZenohSettings(zenoh_connect=endpoint)) as session:  # the environment's
            assert session.info.routers_zid()
    assert "launcher-secret" not in "\n".join(lines)
