"""``uavoran up`` as a supervisor that cleans up: its parts die with it however it dies
(SIGKILL included: the lifeline pipe), so the next ``up`` on the same ports starts; and Ctrl-C
while it starts is a clean stop (``stopped``, status 130), not a crash, and no training job is
marked failed for it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from services.launcher import free_port, port_in_use
from tests.support.loopback import wait_until

PARTS = ("shared_data_layer", "near_rt_ric", "non_rt_ric", "uav_oru")


def _up(data_dir: Path, ports: dict[str, int], *more: str) -> tuple[subprocess.Popen, list[str]]:
    """``uavoran up --json`` as a process in a session of its own (as a terminal starts it),
    its output lines collected."""
    command = [
        sys.executable,
        "-c",
        "from services.cli import main; raise SystemExit(main())",
        "up",
        "--json",
        "--data-dir",
        str(data_dir),
        *(arg for name, port in ports.items() for arg in (f"--{name}-port", str(port))),
        *more,
    ]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        env={**os.environ, "UAVORAN_LOG_LEVEL": "INFO"},
    )
    lines: list[str] = []
    assert process.stdout is not None
    threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True).start()
    return process, lines


def _parts_of(pid: int) -> list[int]:
    """The pids of the service processes ``pid`` started (its children running a part)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and any(f"services.{part}" in cmdline for part in PARTS):
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        stat = (Path("/proc") / str(pid) / "stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


def test_parts_die_with_a_launcher_killed_by_sigkill_and_the_ports_are_free_again(
    tmp_path: Path,
) -> None:
    ports = {name: free_port() for name in ("zenoh", "rapp", "xapp", "sdl")}
    process, lines = _up(tmp_path, ports, "--uavs", "1")
    try:
        up = lambda: any(line.startswith('{"event": "up"') for line in lines)  # noqa: E731
        assert wait_until(up, timeout_s=180), "".join(lines[-40:])
        parts = _parts_of(process.pid)
        assert len(parts) == 4, "".join(lines[-40:])  # SDL, xApp, rApp, one UAV
        process.kill()  # no handler runs: only the lifeline tells the parts
        process.wait(10)
        assert wait_until(lambda: not any(_alive(p) for p in parts), timeout_s=60)
        assert wait_until(lambda: not any(port_in_use(p) for p in ports.values()), 30)
        again, more = _up(tmp_path, ports, "--uavs", "1")
        try:
            assert wait_until(lambda: any('"event": "up"' in line for line in more), 180), "".join(
                more[-40:]
            )
        finally:
            os.killpg(again.pid, signal.SIGINT)
            assert again.wait(60) == 0
    finally:
        if process.poll() is None:
            process.kill()


def test_ctrl_c_while_the_system_starts_is_a_clean_stop(tmp_path: Path) -> None:
    ports = {name: free_port() for name in ("zenoh", "rapp", "xapp", "sdl")}
    # a base bootstrap long enough to be running when the UAV agent starts
    process, lines = _up(
        tmp_path, ports, "--uavs", "1", "--bootstrap-root", "base", "--bootstrap-episodes", "5000"
    )
    # the rApp has queued the bootstrap; the UAV agent (seconds of imports) is not up yet
    queued = lambda: any("bootstrap training" in line for line in lines)  # noqa: E731
    assert wait_until(queued, timeout_s=180), "".join(lines[-40:])
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: every process
    assert process.wait(60) == 130, "".join(lines[-40:])
    output = "".join(lines)
    assert '"event": "up"' not in output, output[-3000:]  # it was still starting
    assert "stopped" in lines[-1] and "exited while starting" not in output, output[-3000:]
    last = {}
    for line in (tmp_path / "rapp_trainings.jsonl").read_text().splitlines():
        entry = json.loads(line)
        last[entry["id"]] = entry["status"]
    assert list(last.values()) == ["interrupted"], last  # the bootstrap: not failed
