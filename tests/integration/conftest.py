"""Fixtures of the integration tests: every service at once (bad input: OpenAPI fuzzing, the
garbage sweep, path traversal), and a Ray head started as an operator starts one."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.everything import Everything, running_everything
from tests.support.loopback import wait_until


@pytest.fixture(scope="module")
def everything(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Everything]:
    """Every service running for the tests of a module, with a seeded store and one UAV
    agent (``sweep-uav``, an id no fuzzed request is likely to send a mission to)."""
    with running_everything(tmp_path_factory.mktemp("everything"), uav_id="sweep-uav") as e:
        yield e


RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_head() -> Iterator[str]:
    """A Ray head on this machine (2 CPUs, its own temporary folder and process group), as an
    operator starts one; its address. Stopped by its process group, never ``ray stop`` (which
    would stop every Ray on the machine)."""
    subprocess.run([RAY, "get-auth-token", "--generate"], check=True, capture_output=True)
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rayh-", dir="/tmp")  # short: Ray's socket paths
    head = subprocess.Popen(
        [RAY, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false"]
        + [f"--temp-dir={temp}", "--disable-usage-stats", "--block"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"

    def up() -> bool:
        check = [RAY, "health-check", "--address", address]
        return subprocess.run(check, capture_output=True).returncode == 0

    try:
        assert wait_until(up, timeout_s=120), "the Ray head never came up"
        yield address
        assert head.poll() is None and up(), "its clients must leave the cluster running"
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
