"""Each service's settings: its own variables on the Zenoh base, nothing of the others';
the launcher's union reads them all."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from services.launcher import SystemSettings
from services.near_rt_ric.settings import XappSettings
from services.non_rt_ric.settings import RappSettings
from services.shared_data_layer.settings import SdlSettings
from services.uav_oru.settings import UavSettings
from uavoran.wire.settings import ZenohSettings

SERVICES = (SdlSettings, RappSettings, XappSettings, UavSettings)


def own_fields(kind: type[ZenohSettings]) -> set[str]:
    """The fields a settings class adds to the Zenoh base."""
    return set(kind.model_fields) - set(ZenohSettings.model_fields)


def test_every_service_builds_on_the_zenoh_base_with_only_its_own_fields() -> None:
    assert own_fields(SdlSettings) == {
        "data_dir",
        "database_url",
        "sdl_host",
        "sdl_port",
        "upload_max_bytes",
        "telemetry_batch_size",
        "telemetry_flush_interval_s",
    }
    assert own_fields(RappSettings) == {
        "data_dir",
        "rapp_host",
        "rapp_port",
        "rapp_bootstrap",
        "rapp_bootstrap_root",
        "rapp_bootstrap_episodes",
        "api_token",
        "ray_address",
    }
    assert own_fields(XappSettings) == {"xapp_host", "xapp_port", "xapp_max_batch"}
    assert own_fields(UavSettings) == {
        "data_dir",
        "uav_id",
        "uav_action_deadline_ms",
        "uav_step_interval_ms",
        "uav_telemetry_cache_samples",
    }
    assert all(issubclass(kind, ZenohSettings) for kind in SERVICES)


def test_the_system_settings_are_the_union_of_the_services() -> None:
    union = set().union(*(kind.model_fields for kind in SERVICES))
    assert set(SystemSettings.model_fields) == union


def test_the_sdl_defaults(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    monkeypatch.delenv("UAVORAN_DATA_DIR", raising=False)  # (tests/conftest.py sets one)
    settings = SdlSettings()
    assert settings.data_dir == tmp_path / "uavoran"
    assert settings.database_url == f"sqlite:///{tmp_path / 'uavoran' / 'sdl.sqlite3'}"
    assert settings.sdl_port == 8002


def test_each_service_reads_its_variables_and_ignores_the_others(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    env = {
        "UAVORAN_ZENOH_CONNECT": "tcp/10.0.0.1:7447",
        "UAVORAN_DATA_DIR": str(tmp_path),
        "UAVORAN_DATABASE_URL": "postgresql+psycopg://u@db/sdl",
        "UAVORAN_SDL_PORT": "9002",
        "UAVORAN_UPLOAD_MAX_BYTES": "1000",
        "UAVORAN_RAPP_PORT": "9000",
        "UAVORAN_XAPP_MAX_BATCH": "8",
        "UAVORAN_UAV_ACTION_DEADLINE_MS": "20",
    }
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    sdl = SdlSettings()
    assert (sdl.data_dir, sdl.sdl_port, sdl.upload_max_bytes) == (tmp_path, 9002, 1000)
    assert sdl.database_url == "postgresql+psycopg://u@db/sdl"
    assert (RappSettings().rapp_port, RappSettings().data_dir) == (9000, tmp_path)
    assert XappSettings().xapp_max_batch == 8
    assert UavSettings().uav_action_deadline_ms == 20
    for kind in SERVICES:
        assert kind().zenoh_connect == ["tcp/10.0.0.1:7447"]
    system = SystemSettings()
    assert (system.sdl_port, system.rapp_port, system.xapp_max_batch) == (9002, 9000, 8)
    assert system.database_url == "postgresql+psycopg://u@db/sdl"


def test_the_system_settings_refuse_a_bad_value_of_any_service(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("UAVORAN_UAV_ACTION_DEADLINE_MS", "0")
    with pytest.raises(ValueError, match="uav_action_deadline_ms"):
        SystemSettings()
    assert SdlSettings().sdl_port == 8002  # not the SDL's variable


def test_uav_id_takes_the_host_name_in_place_of_its_placeholder(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(socket, "gethostname", lambda: "3f2a9c0d1e4b")
    monkeypatch.setenv("UAVORAN_UAV_ID", "uav-{hostname}")
    assert UavSettings().uav_id == "uav-3f2a9c0d1e4b"
    assert UavSettings(uav_id="uav-7").uav_id == "uav-7"
