"""A UAV agent killed with SIGKILL mid-flight, while the SDL is down, loses no telemetry
sample it had written: the restarted agent delivers its outbox, and ends the mission it had
in hand as FAILED with the reason. Real processes: the agent is ``python -m
services.uav_oru``, the SDL a real service on SQLite, over a real Zenoh router."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sqlalchemy import select

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.storage.tables import TelemetryRow
from tests.support.loopback import (
    client_settings,
    collect,
    sqlite_sdl_settings,
    wait_until,
    zenoh_router,
)
from tests.support.models import untrained_base
from uavoran.model.wire import model_artifact
from uavoran.wire import codec, keys
from uavoran.wire.messages import Mission, MissionStatus, Telemetry
from uavoran.wire.query import upload
from uavoran.wire.session import open_session

UAV = "uav-5"


def _agent(endpoint: str, data_dir: Path) -> subprocess.Popen:
    """``python -m services.uav_oru``: a 50-ms flight step, no xApp (local actions)."""
    env = {
        **os.environ,
        "UAVORAN_ZENOH_MODE": "client",
        "UAVORAN_ZENOH_CONNECT": endpoint,
        "UAVORAN_UAV_ID": UAV,
        "UAVORAN_DATA_DIR": str(data_dir),
        "UAVORAN_UAV_STEP_INTERVAL_MS": "50",
        "UAVORAN_UAV_ACTION_DEADLINE_MS": "5",
    }
    return subprocess.Popen([sys.executable, "-m", "services.uav_oru"], env=env)


def _stored_steps(sdl: SharedDataLayer, mission_id: str) -> set[int]:
    with sdl.sessions() as session:
        query = select(TelemetryRow.step).where(TelemetryRow.mission_id == mission_id)
        return set(session.scalars(query))


def test_a_uav_agent_killed_mid_flight_loses_no_sample_it_wrote(tmp_path: Path) -> None:
    with zenoh_router() as (_router, endpoint):
        settings = sqlite_sdl_settings(endpoint, tmp_path)
        client = open_session(client_settings(endpoint))
        telemetry = collect(client, keys.uav_telemetry(UAV), Telemetry)
        statuses = collect(client, keys.uav_mission_status(UAV), MissionStatus)
        alive = client.liveliness()
        up = lambda: len(list(alive.get(keys.uav_alive(UAV)))) == 1  # noqa: E731
        sdl = SharedDataLayer(settings, rest=False).start()
        agent = _agent(endpoint, tmp_path / "uav-data")
        try:
            base = untrained_base()
            upload(client, keys.UploadKind.MODELS, model_artifact(base))
            assert wait_until(up, timeout_s=120)
            mission = Mission(
                mission_id="m-killed",
                uav_id=UAV,
                scenario="env2",
                base_model_id=base.model_id,
                finetune_episodes=0,
            )
            mission.start.x_m, mission.start.y_m = 200.0, 200.0
            mission.target.x_m, mission.target.y_m = 1500.0, 1500.0
            codec.put(client, keys.uav_mission(UAV), mission)
            assert wait_until(lambda: len(telemetry) >= 5, timeout_s=120)
            sdl.stop()  # from here on the samples are on the wire and in the outbox only
            before = len(telemetry)
            assert wait_until(lambda: len(telemetry) >= before + 20, timeout_s=60)
            agent.kill()  # SIGKILL mid-flight: its Zenoh cache dies with it
            agent.wait(10)
            flown = {s.step for s in telemetry if s.mission_id == "m-killed"}
            assert max(flown) >= 24

            sdl = SharedDataLayer(settings, rest=False).start()
            stored = _stored_steps(sdl, "m-killed")
            assert not flown <= stored  # the live samples after the SDL stopped are not stored
            agent = _agent(endpoint, tmp_path / "uav-data")
            assert wait_until(lambda: flown <= _stored_steps(sdl, "m-killed"), timeout_s=120)
            stored = _stored_steps(sdl, "m-killed")
            assert stored == set(range(len(stored)))  # every step once, none missing
            ended = lambda: any(s.phase == MissionStatus.PHASE_FAILED for s in statuses)  # noqa: E731
            assert wait_until(ended, timeout_s=30)
            failed = [s for s in statuses if s.phase == MissionStatus.PHASE_FAILED]
            assert "restarted while the mission was flying at step" in failed[-1].detail
            assert sdl.telemetry.stats.uploaded >= len(flown)
        finally:
            agent.kill()
            agent.wait(10)
            sdl.stop()
            client.close()


def test_an_agent_stopped_before_its_result_is_acked_ends_the_mission_as_flown(
    tmp_path: Path, monkeypatch
) -> None:
    # the flight is over and its result published; the agent stops while the result's upload
    # waits for its ack: the mission ends as it was flown (not "abandoned"), and the next
    # agent delivers the result from its outbox
    from services.shared_data_layer.storage import reads
    from services.uav_oru.app import UavAgent
    from services.uav_oru.outbox import Outbox
    from services.uav_oru.settings import UavSettings
    from uavoran.wire.retry import Stopped

    deliver = Outbox.deliver

    def stalled(self, session, kind, message, stop):
        if kind is keys.UploadKind.MISSION_RESULTS:
            self._db.execute(  # written to the outbox, never acked
                "INSERT INTO uploads (kind, message) VALUES (?, ?)",
                (kind.value, message.SerializeToString()),
            )
            raise Stopped("stopped before the missions/results upload succeeded")
        return deliver(self, session, kind, message, stop)

    with zenoh_router() as (_router, endpoint):
        settings = sqlite_sdl_settings(endpoint, tmp_path)
        with (
            SharedDataLayer(settings, rest=False) as sdl,
            open_session(client_settings(endpoint)) as client,
        ):
            statuses = collect(client, keys.uav_mission_status("uav-6"), MissionStatus)
            base = untrained_base()
            upload(client, keys.UploadKind.MODELS, model_artifact(base))
            agent_settings = client_settings(
                endpoint, UavSettings, uav_id="uav-6", uav_action_deadline_ms=5, data_dir=tmp_path
            )
            mission = Mission(
                mission_id="m-unacked", uav_id="uav-6", scenario="env2", base_model_id=base.model_id
            )
            mission.target.x_m, mission.target.y_m = 1500.0, 1500.0
            monkeypatch.setattr(Outbox, "deliver", stalled)
            with UavAgent(agent_settings):
                alive = client.liveliness()
                assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-6")))) == 1)
                codec.put(client, keys.uav_mission("uav-6"), mission)
                final = (MissionStatus.PHASE_COMPLETED, MissionStatus.PHASE_NOT_REACHED)
                ended = lambda: any(s.phase in final for s in statuses)  # noqa: E731
                assert wait_until(ended, timeout_s=120), statuses
            assert not any(s.phase == MissionStatus.PHASE_FAILED for s in statuses), statuses
            monkeypatch.setattr(Outbox, "deliver", deliver)
            # (the SDL may have it from the result's publication; the outbox delivers it too)
            with UavAgent(agent_settings):

                def delivered() -> bool:
                    with sdl.sessions() as session:
                        return reads.mission_result(session, "m-unacked") is not None

                assert wait_until(delivered, timeout_s=60)
            box = Outbox(tmp_path / "uav" / "uav-6" / "outbox.sqlite3")
            try:
                assert box.pending()["uploads"] == 0  # delivered, and gone from the outbox
            finally:
                box.close()
