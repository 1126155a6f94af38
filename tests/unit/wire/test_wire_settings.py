"""Settings from UAVORAN_* environment variables; Zenoh configuration built from them."""

import json
import socket
from pathlib import Path

import pytest

from uavoran.wire.session import zenoh_config
from uavoran.wire.settings import DEFAULT_ROUTER_ENDPOINT, Settings


def test_defaults(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    monkeypatch.delenv("UAVORAN_DATA_DIR", raising=False)  # (tests/conftest.py sets one)
    settings = Settings()
    assert settings.zenoh_mode == "client"
    assert settings.zenoh_connect == [DEFAULT_ROUTER_ENDPOINT]
    assert settings.data_dir == tmp_path / "uavoran"
    assert settings.database_url == f"sqlite:///{tmp_path / 'uavoran' / 'sdl.sqlite3'}"
    assert settings.sdl_port == 8002


def test_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    env = {
        "UAVORAN_ZENOH_MODE": "peer",
        "UAVORAN_ZENOH_CONNECT": "tcp/10.0.0.1:7447, tcp/10.0.0.2:7447",
        "UAVORAN_ZENOH_LISTEN": '["tcp/127.0.0.1:7448"]',
        "UAVORAN_ZENOH_USER": "sdl",
        "UAVORAN_ZENOH_PASSWORD": "secret",
        "UAVORAN_DATA_DIR": str(tmp_path),
        "UAVORAN_DATABASE_URL": "postgresql+psycopg://u@db/sdl",
        "UAVORAN_SDL_PORT": "9002",
        "UAVORAN_UPLOAD_MAX_BYTES": "1000",
    }
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    settings = Settings()
    assert settings.zenoh_connect == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]
    assert settings.zenoh_listen == ["tcp/127.0.0.1:7448"]
    assert settings.zenoh_password is not None
    assert "secret" not in repr(settings)
    assert settings.database_url == "postgresql+psycopg://u@db/sdl"
    assert (settings.data_dir, settings.sdl_port, settings.upload_max_bytes) == (
        tmp_path,
        9002,
        1000,
    )
    config = zenoh_config(settings)
    assert json.loads(config.get_json("mode")) == "peer"
    assert json.loads(config.get_json("connect/endpoints")) == settings.zenoh_connect
    assert json.loads(config.get_json("listen/endpoints")) == settings.zenoh_listen
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) == "sdl"
    assert json.loads(config.get_json("transport/auth/usrpwd/password")) == "secret"
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


def test_router_mode_listens_on_the_router_endpoint_and_connects_nowhere() -> None:
    settings = Settings(zenoh_mode="router")
    assert (settings.zenoh_listen, settings.zenoh_connect) == ([DEFAULT_ROUTER_ENDPOINT], [])
    explicit = Settings(zenoh_mode="router", zenoh_connect=["tcp/10.0.0.1:7447"])
    assert explicit.zenoh_connect == ["tcp/10.0.0.1:7447"]


def test_bad_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="zenoh_mode"):
        Settings(zenoh_mode="broker")


def test_uav_id_takes_the_host_name_in_place_of_its_placeholder(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(socket, "gethostname", lambda: "3f2a9c0d1e4b")
    monkeypatch.setenv("UAVORAN_UAV_ID", "uav-{hostname}")
    assert Settings().uav_id == "uav-3f2a9c0d1e4b"
    assert Settings(uav_id="uav-7").uav_id == "uav-7"


def test_tls_settings_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    env = {
        "UAVORAN_ZENOH_CONNECT": "tls/zenoh:7447",
        "UAVORAN_ZENOH_TLS_ROOT_CA": "/certs/ca.pem",
        "UAVORAN_ZENOH_TLS_CERTIFICATE": "/certs/client.pem",
        "UAVORAN_ZENOH_TLS_PRIVATE_KEY": "/certs/client.key",
        "UAVORAN_ZENOH_TLS_MUTUAL": "true",
    }
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    config = zenoh_config(Settings())
    tls = json.loads(config.get_json("transport/link/tls"))
    assert tls["root_ca_certificate"] == "/certs/ca.pem"
    for side in ("listen", "connect"):  # one identity, on listeners and on connections
        assert tls[f"{side}_certificate"] == "/certs/client.pem"
        assert tls[f"{side}_private_key"] == "/certs/client.key"
    assert tls["enable_mtls"] is True


def test_without_tls_settings_zenoh_keeps_its_tls_defaults() -> None:
    tls = json.loads(zenoh_config(Settings()).get_json("transport/link/tls"))
    assert set(tls.values()) == {None}


@pytest.mark.parametrize(
    ("settings", "reason"),
    [
        ({"zenoh_tls_certificate": "/c.pem"}, "go together"),
        ({"zenoh_tls_private_key": "/c.key"}, "go together"),
        ({"zenoh_tls_mutual": True, "zenoh_tls_root_ca": "/ca.pem"}, "zenoh_tls_mutual needs"),
        (
            {
                "zenoh_tls_mutual": True,
                "zenoh_tls_certificate": "/c",
                "zenoh_tls_private_key": "/k",
            },
            "zenoh_tls_mutual needs",
        ),
    ],
)
def test_incomplete_tls_settings_are_refused(settings: dict[str, object], reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        Settings(**settings)
