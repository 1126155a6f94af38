"""The UAV agent's outbox on disk: what it holds outlives the process that wrote it, one
agent holds it at a time, and a mission in hand keeps its last status."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from services.uav_oru.outbox import Outbox, outbox_path
from uavoran.errors import UserError
from uavoran.wire.messages import Mission, MissionStatus


def test_the_outbox_lives_under_the_data_dir_by_uav_id(tmp_path: Path) -> None:
    assert outbox_path(tmp_path, "uav-3") == tmp_path / "uav" / "uav-3" / "outbox.sqlite3"
    with pytest.raises(Exception, match="uav id"):
        outbox_path(tmp_path, "../uav-3")


def test_what_a_killed_process_wrote_is_there_for_the_next(tmp_path: Path) -> None:
    path = tmp_path / "outbox.sqlite3"
    # a process writes three samples and a mission in hand, then dies without closing
    script = f"""
import os
from pathlib import Path
from services.uav_oru.outbox import Outbox
from uavoran.wire.messages import Mission, MissionStatus, Telemetry
box = Outbox(Path({str(path)!r}))
box.take(Mission(mission_id="m-1", uav_id="uav-1", scenario="env1"))
for step in range(3):
    box.add_telemetry(Telemetry(uav_id="uav-1", mission_id="m-1", step=step))
box.record_status(MissionStatus(mission_id="m-1", phase=MissionStatus.PHASE_FLYING, step=2))
os.kill(os.getpid(), 9)
"""
    died = subprocess.run([sys.executable, "-c", script], check=False)
    assert died.returncode == -9
    box = Outbox(path)  # the lock died with the process
    try:
        assert box.pending() == {"telemetry": 3, "uploads": 0, "in_hand": 1}
        [held] = box.in_hand()
        assert held.mission.mission_id == "m-1"
        assert held.status is not None and held.status.step == 2
        assert [s.step for _, s in box._telemetry_batch("m-1")] == [0, 1, 2]
        assert box._telemetry_batch("m-2") == []
        box.release("m-1")
        assert box.in_hand() == []
    finally:
        box.close()


def test_a_second_agent_on_the_same_outbox_is_refused(tmp_path: Path) -> None:
    first = Outbox(tmp_path / "outbox.sqlite3")
    try:
        with pytest.raises(UserError, match="another UAV agent holds the outbox"):
            Outbox(tmp_path / "outbox.sqlite3")
    finally:
        first.close()
    Outbox(tmp_path / "outbox.sqlite3").close()  # free again


def test_a_status_is_recorded_only_for_a_mission_in_hand(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "outbox.sqlite3")
    try:
        box.record_status(MissionStatus(mission_id="m-9", phase=MissionStatus.PHASE_FAILED))
        assert box.in_hand() == []
        box.take(Mission(mission_id="m-9"))
        assert box.in_hand()[0].status is None
        box.record_status(MissionStatus(mission_id="m-9", phase=MissionStatus.PHASE_COMPLETED))
        assert box.in_hand()[0].status.phase == MissionStatus.PHASE_COMPLETED
    finally:
        box.close()
