"""``uavoran up``'s configuration and supervision, without starting the system: settings
from the environment under the options, ports checked up front, a dead part restarted with
back-off and one that keeps dying stopping the system."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from services.cli import build_system_parser, main, system_config
from services.launcher import MAX_DEATHS_PER_MINUTE, RESTART_BACKOFF_S, Part, System, SystemConfig
from uavoran.errors import UserError


def _config(*argv: str) -> SystemConfig:
    args = build_system_parser().parse_args(["up", *argv])
    return system_config(args)


def test_up_takes_the_uavoran_variables_unless_an_option_overrides(monkeypatch, tmp_path):
    monkeypatch.setenv("UAVORAN_DATA_DIR", str(tmp_path / "from-env"))
    monkeypatch.setenv("UAVORAN_RAPP_PORT", "9100")
    monkeypatch.setenv("UAVORAN_RAPP_BOOTSTRAP_EPISODES", "77")
    monkeypatch.setenv("UAVORAN_DATABASE_URL", "postgresql+psycopg://u@h/db")
    config = _config()
    assert config.data_dir == tmp_path / "from-env"
    assert (config.rapp_port, config.xapp_port) == (9100, 8001)
    assert config.bootstrap_episodes == 77
    assert config.database_url == "postgresql+psycopg://u@h/db"
    config = _config("--data-dir", str(tmp_path / "opt"), "--rapp-port", "9200")
    assert config.data_dir == tmp_path / "opt" and config.rapp_port == 9200


def test_the_default_sqlite_database_moves_with_the_data_dir_option(monkeypatch, tmp_path):
    monkeypatch.setenv("UAVORAN_DATA_DIR", str(tmp_path / "from-env"))
    monkeypatch.delenv("UAVORAN_DATABASE_URL", raising=False)
    config = _config("--data-dir", str(tmp_path / "opt"))
    assert config.database_url == ""  # the SDL's SQLite file in --data-dir, not in from-env
    assert System(config)._env("sdl")["UAVORAN_DATA_DIR"] == str(tmp_path / "opt")
    assert "UAVORAN_DATABASE_URL" not in System(config)._env("sdl")


@pytest.mark.parametrize(
    ("name", "value", "field"),
    [
        ("UAVORAN_XAPP_MAX_BATCH", "0", "xapp_max_batch"),
        ("UAVORAN_UAV_ACTION_DEADLINE_MS", "soon", "uav_action_deadline_ms"),
        ("UAVORAN_TELEMETRY_BATCH_SIZE", "-1", "telemetry_batch_size"),
    ],
)
def test_up_refuses_a_malformed_variable_of_any_part_before_anything_starts(
    monkeypatch, name, value, field
):
    monkeypatch.setenv(name, value)
    with pytest.raises(UserError, match=rf"bad UAVORAN_\* setting: .*{field}"):
        _config()


def test_demo_runs_on_free_ports_unless_told_otherwise(monkeypatch):
    for name in ("RAPP", "XAPP", "SDL"):
        monkeypatch.delenv(f"UAVORAN_{name}_PORT", raising=False)
    args = build_system_parser().parse_args(["demo"])
    config = system_config(args, default_port=0)
    assert (config.zenoh_port, config.rapp_port, config.xapp_port, config.sdl_port) == (0,) * 4
    monkeypatch.setenv("UAVORAN_RAPP_PORT", "9300")
    assert system_config(args, default_port=0).rapp_port == 9300


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--rapp-port", "99999"], "argument --rapp-port: 99999 is not between 0 and 65535"),
        (["--uavs", "0"], "argument --uavs: 0 is not >= 1"),
        (["--bootstrap-episodes", "-3"], "argument --bootstrap-episodes: -3 is not >= 1"),
        (["--sdl-port", "x"], "argument --sdl-port: 'x' is not an integer"),
    ],
)
def test_bad_numbers_are_refused_while_parsing(argv, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["up", *argv])
    assert exit_.value.code == 2
    assert says in capsys.readouterr().err


def test_a_busy_port_is_named_in_one_line_before_anything_starts(tmp_path):
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        busy = holder.getsockname()[1]
        config = SystemConfig(
            data_dir=tmp_path, rapp_port=busy, zenoh_port=0, xapp_port=0, sdl_port=0
        )
        with pytest.raises(UserError) as error:
            System(config)
    message = str(error.value)
    assert f"port {busy} (--rapp-port / UAVORAN_RAPP_PORT) is already in use" in message
    assert "\n" not in message
    twice = SystemConfig(
        data_dir=tmp_path, zenoh_port=0, rapp_port=8123, xapp_port=8123, sdl_port=0
    )
    with pytest.raises(UserError, match="port 8123 is given twice"):
        System(twice)


def test_a_port_whose_connections_linger_in_time_wait_is_free_as_the_servers_see_it():
    from services.launcher import port_in_use

    with socket.socket() as listener:
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        assert port_in_use(port)  # a listener holds it
        client = socket.create_connection(("127.0.0.1", port))
        accepted, _ = listener.accept()
        accepted.close()  # the server side closes first: its end stays in TIME_WAIT
        client.close()
    with socket.socket() as plain, pytest.raises(OSError):
        plain.bind(("127.0.0.1", port))  # a bind without SO_REUSEADDR is refused...
    assert not port_in_use(port)  # ...but a server would bind it, so it is free
    with socket.socket() as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", port))
        server.listen()


def test_a_dead_part_is_restarted_with_backoff_and_one_that_keeps_dying_stops_the_system(
    tmp_path: Path,
) -> None:
    free = SystemConfig(data_dir=tmp_path, zenoh_port=0, rapp_port=0, xapp_port=0, sdl_port=0)
    system = System(free)
    lines: list[str] = []
    # a real child that exits at once, as a part crashing at every start would
    part = Part("crasher", "platform", dict(os.environ), lines.append)
    system.parts.append(part)
    now = 1000.0
    for death in range(1, MAX_DEATHS_PER_MINUTE):
        part.process.wait(30)
        assert system.supervise(now) == []  # found dead: restart scheduled, not yet done
        wait_s = RESTART_BACKOFF_S[death - 1]
        assert part.restart_at == pytest.approx(now + wait_s)
        assert system.supervise(now + wait_s - 0.01) == []
        now += wait_s
        assert system.supervise(now) == ["crasher"]
    part.process.wait(30)
    with pytest.raises(
        UserError, match=rf"crasher died {MAX_DEATHS_PER_MINUTE} times within a minute"
    ):
        system.supervise(now)
    assert lines and all(line.startswith("[crasher] ") for line in lines)  # its output relayed


def test_deaths_more_than_a_minute_apart_keep_restarting(tmp_path: Path) -> None:
    free = SystemConfig(data_dir=tmp_path, zenoh_port=0, rapp_port=0, xapp_port=0, sdl_port=0)
    system = System(free)
    part = Part("flaky", "platform", dict(os.environ), lambda _line: None)
    system.parts.append(part)
    now = 0.0
    for _ in range(2 * MAX_DEATHS_PER_MINUTE):
        part.process.wait(30)
        system.supervise(now)
        assert part.restart_at == pytest.approx(now + RESTART_BACKOFF_S[0])
        assert system.supervise(part.restart_at) == ["flaky"]
        now += 61.0
