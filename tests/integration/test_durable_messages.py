"""Messages that must not be lost across restarts, on real Zenoh sessions: a mission the rApp
publishes while the router is closed reaches its UAV when the router is back; a restarted rApp
lists the missions it published (its journal) and catches up on the statuses and results its
UAVs published while it was down (their caches); a model registered while the xApp's router
was closed becomes its latest when the router is back; a UAV agent does not fly a mission
published before it started, and fails it with the reason."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from services.non_rt_ric.bus.missions import MissionBoard, MissionPhase, TrackedMission
from services.non_rt_ric.core.journal import Journal
from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from services.uav_oru.app import PUBLISHED_BEFORE_START, UavAgent
from services.uav_oru.publishers import UavPublishers
from services.uav_oru.settings import UavSettings
from tests.support.loopback import RestartableRouter, client_settings, wait_until
from tests.support.models import observations, saved_model
from tests.support.xapp import ask, publish
from uavoran.wire import durable, keys
from uavoran.wire.codec import decode
from uavoran.wire.messages import Mission, MissionResult, MissionStatus
from uavoran.wire.session import open_session

Phase = MissionStatus.Phase


@pytest.fixture
def router() -> Iterator[RestartableRouter]:
    with RestartableRouter() as router:
        yield router


class Uav:
    """A UAV's side of the wire: its mission subscriber and its status and result
    publishers, as the UAV agent declares them."""

    def __init__(self, session: zenoh.Session, uav_id: str = "uav-1") -> None:
        self.uav_id = uav_id
        self.missions: list[str] = []
        self.publishers = UavPublishers.declare(session, uav_id)
        self._declared = durable.declare_subscriber(
            session, keys.uav_mission(uav_id), self._on_mission, on_miss=lambda _miss: None
        )

    def _on_mission(self, sample: zenoh.Sample) -> None:
        self.missions.append(decode(Mission, sample.payload, sample.encoding).mission_id)

    def status(self, mission_id: str, phase: MissionStatus.Phase) -> None:
        message = MissionStatus(mission_id=mission_id, uav_id=self.uav_id, phase=phase)
        durable.publish(self.publishers.status, message)

    def result(self, mission_id: str, reached: bool) -> None:
        message = MissionResult(mission_id=mission_id, uav_id=self.uav_id, reached=reached)
        durable.publish(self.publishers.result, message)


def tracked(mission_id: str, uav_id: str = "uav-1") -> TrackedMission:
    mission = Mission(
        mission_id=mission_id,
        uav_id=uav_id,
        scenario="base",
        created_unix_ms=int(time.time() * 1e3),
    )
    return TrackedMission(mission, altitude_m=100.0, served_users=5, served_fraction=0.5)


def test_a_mission_published_while_the_router_is_closed_reaches_its_uav(
    router: RestartableRouter, tmp_path: Path
) -> None:
    with (
        open_session(client_settings(router.endpoint)) as rapp,
        open_session(client_settings(router.endpoint)) as uav_session,
    ):
        board = MissionBoard(rapp, Journal(tmp_path / "missions.jsonl"))
        declared = board.declare()
        uav = Uav(uav_session)
        board.publish(tracked("m-1"))
        assert wait_until(lambda: uav.missions == ["m-1"])
        router.close()
        board.publish(tracked("m-2"))  # nobody receives it now
        uav.status("m-1", Phase.PHASE_FLYING)  # nor this
        time.sleep(1.0)
        router.open()
        assert wait_until(lambda: uav.missions == ["m-1", "m-2"], timeout_s=30), uav.missions
        assert wait_until(lambda: _phase(board, "m-1") == MissionPhase.FLYING, timeout_s=30)
        for entity in declared:
            entity.undeclare()
        board.close()


def test_a_restarted_rapp_lists_its_missions_and_catches_up_on_what_ended_meanwhile(
    router: RestartableRouter, tmp_path: Path
) -> None:
    journal = tmp_path / "missions.jsonl"
    with open_session(client_settings(router.endpoint)) as uav_session:
        uav = Uav(uav_session)
        with open_session(client_settings(router.endpoint)) as rapp:
            board = MissionBoard(rapp, Journal(journal))
            declared = board.declare()
            for mission_id in ("m-done", "m-1", "m-2"):
                board.publish(tracked(mission_id))
            assert wait_until(lambda: len(uav.missions) == 3)
            uav.result("m-done", reached=True)
            uav.status("m-done", Phase.PHASE_COMPLETED)
            uav.status("m-1", Phase.PHASE_FLYING)
            assert wait_until(lambda: _phase(board, "m-done") == MissionPhase.COMPLETED)
            assert wait_until(lambda: _phase(board, "m-1") == MissionPhase.FLYING)
            for entity in declared:
                entity.undeclare()
            board.close()
        # the rApp is down: m-1 ends, m-2 fails
        uav.result("m-1", reached=False)
        uav.status("m-1", Phase.PHASE_NOT_REACHED)
        uav.status("m-2", Phase.PHASE_FAILED)
        time.sleep(1.0)  # (their heartbeats go by too: only the caches' history has them)
        with open_session(client_settings(router.endpoint)) as rapp:
            board = MissionBoard(rapp, Journal(journal))
            assert [t.mission.mission_id for t in board.list()] == ["m-2", "m-1", "m-done"]
            declared = board.declare()
            assert wait_until(lambda: _phase(board, "m-1") == MissionPhase.NOT_REACHED, 30)
            assert wait_until(lambda: _phase(board, "m-2") == MissionPhase.FAILED, 30)
            # (the status and the result come from two caches, in either order)
            assert wait_until(lambda: getattr(board.get("m-1"), "result", None) is not None)
            done, ended = board.get("m-done"), board.get("m-1")
            for entity in declared:
                entity.undeclare()
            board.close()
    assert done is not None and done.result is not None and done.result.reached
    assert ended is not None and ended.result is not None and not ended.result.reached


def test_a_mission_no_uav_received_is_published_again_by_the_restarted_rapp(
    router: RestartableRouter, tmp_path: Path
) -> None:
    journal = tmp_path / "missions.jsonl"
    with open_session(client_settings(router.endpoint)) as rapp:
        board = MissionBoard(rapp, Journal(journal))
        declared = board.declare()
        board.publish(tracked("m-unheard"))  # its UAV is not up: only this rApp's cache has it
        for entity in declared:
            entity.undeclare()
        board.close()
    with open_session(client_settings(router.endpoint)) as uav_session:
        uav = Uav(uav_session)
        time.sleep(1.0)
        assert uav.missions == []  # the cache went with the rApp
        with open_session(client_settings(router.endpoint)) as rapp:
            board = MissionBoard(rapp, Journal(journal))
            declared = board.declare()
            assert wait_until(lambda: uav.missions == ["m-unheard"], 30)
            for entity in declared:
                entity.undeclare()
            board.close()


def test_a_model_registered_while_the_xapps_router_is_closed_becomes_its_latest(
    tmp_path: Path,
) -> None:
    # the SDL at the core site, the xApp behind a second router that links to the first
    with RestartableRouter() as core, RestartableRouter(connect=[core.endpoint]) as edge:
        sdl_settings = client_settings(
            core.endpoint,
            SdlSettings,
            database_url=f"sqlite:///{tmp_path / 'sdl.sqlite3'}",
            data_dir=tmp_path,
        )
        xapp_settings = client_settings(edge.endpoint, XappSettings, xapp_port=0)
        with (
            SharedDataLayer(sdl_settings, rest=False),
            open_session(client_settings(core.endpoint)) as client,
            NearRtRic(xapp_settings, rest=False) as xapp,
            open_session(client_settings(edge.endpoint)) as edge_client,
        ):
            old, new = saved_model(seed=1), saved_model(seed=2)
            publish(client, old, created_unix_ms=1_000)
            observation = observations(1)[0]
            assert wait_until(lambda: _answers(edge_client, observation) == old.model_id, 30)
            edge.close()
            publish(client, new, created_unix_ms=2_000)  # its event does not reach the xApp
            time.sleep(1.0)
            assert xapp.actions.policies.latest()["base"] == old.model_id
            edge.open()
            assert wait_until(
                lambda: xapp.actions.policies.latest()["base"] == new.model_id, timeout_s=30
            )


def test_a_mission_published_before_its_uav_agent_started_fails_with_the_reason(
    router: RestartableRouter, tmp_path: Path
) -> None:
    # the rApp's cache holds it for the agent's predecessor (or no agent was up): the agent
    # that starts now does not fly it, and says so, so that it does not wait forever
    with open_session(client_settings(router.endpoint)) as rapp:
        board = MissionBoard(rapp, Journal(tmp_path / "missions.jsonl"))
        declared = board.declare()
        board.publish(tracked("m-before"))
        time.sleep(0.05)
        settings = client_settings(router.endpoint, UavSettings, uav_id="uav-1")
        with UavAgent(settings):
            assert wait_until(lambda: _phase(board, "m-before") == MissionPhase.FAILED, 30)
        failed = board.get("m-before")
        for entity in declared:
            entity.undeclare()
        board.close()
    assert failed is not None and failed.detail == PUBLISHED_BEFORE_START


def _phase(board: MissionBoard, mission_id: str) -> MissionPhase | None:
    found = board.get(mission_id)
    return None if found is None else found.phase


def _answers(session: zenoh.Session, observation) -> str | None:
    try:
        return ask(session, observation).model_id
    except Exception:
        return None
