"""Zenoh settings from UAVORAN_ZENOH_* environment variables; the Zenoh configuration built
from them."""

import json

import pytest

from uavoran.wire.session import zenoh_config
from uavoran.wire.settings import DEFAULT_ROUTER_ENDPOINT, ZenohSettings


def test_defaults() -> None:
    settings = ZenohSettings()
    assert settings.zenoh_mode == "client"
    assert settings.zenoh_connect == [DEFAULT_ROUTER_ENDPOINT]
    assert settings.zenoh_listen == [] and settings.zenoh_user is None


def test_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    env = {
        "UAVORAN_ZENOH_MODE": "peer",
        "UAVORAN_ZENOH_CONNECT": "tcp/10.0.0.1:7447, tcp/10.0.0.2:7447",
        "UAVORAN_ZENOH_LISTEN": '["tcp/127.0.0.1:7448"]',
        "UAVORAN_ZENOH_USER": "sdl",
        "UAVORAN_ZENOH_PASSWORD": "secret",
        "UAVORAN_SDL_PORT": "9002",  # another part's: ignored here
    }
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    settings = ZenohSettings()
    assert settings.zenoh_connect == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]
    assert settings.zenoh_listen == ["tcp/127.0.0.1:7448"]
    assert settings.zenoh_password is not None
    assert "secret" not in repr(settings)
    assert not hasattr(settings, "sdl_port")
    config = zenoh_config(settings)
    assert json.loads(config.get_json("mode")) == "peer"
    assert json.loads(config.get_json("connect/endpoints")) == settings.zenoh_connect
    assert json.loads(config.get_json("listen/endpoints")) == settings.zenoh_listen
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) == "sdl"
    assert json.loads(config.get_json("transport/auth/usrpwd/password")) == "secret"
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


def test_router_mode_listens_on_the_router_endpoint_and_connects_nowhere() -> None:
    settings = ZenohSettings(zenoh_mode="router")
    assert (settings.zenoh_listen, settings.zenoh_connect) == ([DEFAULT_ROUTER_ENDPOINT], [])
    explicit = ZenohSettings(zenoh_mode="router", zenoh_connect=["tcp/10.0.0.1:7447"])
    assert explicit.zenoh_connect == ["tcp/10.0.0.1:7447"]


def test_bad_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="zenoh_mode"):
        ZenohSettings(zenoh_mode="broker")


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
    config = zenoh_config(ZenohSettings())
    tls = json.loads(config.get_json("transport/link/tls"))
    assert tls["root_ca_certificate"] == "/certs/ca.pem"
    for side in ("listen", "connect"):  # one identity, on listeners and on connections
        assert tls[f"{side}_certificate"] == "/certs/client.pem"
        assert tls[f"{side}_private_key"] == "/certs/client.key"
    assert tls["enable_mtls"] is True


def test_without_tls_settings_zenoh_keeps_its_tls_defaults() -> None:
    tls = json.loads(zenoh_config(ZenohSettings()).get_json("transport/link/tls"))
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
        ZenohSettings(**settings)
