"""One whole mission through the UAV agent over real Zenoh and a real SDL (SQLite): base
model download, fine-tune, acked uploads, flight with telemetry for every step, and the
stored result; and a mission to a scenario registered in the SDL only. No xApp runs here, so
every action is the UAV's own (local fallback); the xApp hop is covered by the system tests."""

from __future__ import annotations

import time

import numpy as np

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.storage import reads
from services.uav_oru.app import UavAgent
from services.uav_oru.settings import UavSettings
from tests.support import factories
from tests.support.loopback import client_settings, collect, wait_until
from tests.support.models import FINETUNE, untrained_base
from uavoran.agent.transfer import default_config
from uavoran.env.core import TrajectoryCore
from uavoran.env.scenarios import registered_names, unregister
from uavoran.model.wire import model_artifact
from uavoran.wire import codec, keys
from uavoran.wire.messages import (
    Mission,
    MissionCancel,
    MissionResult,
    MissionStatus,
    ModelArtifact,
    Telemetry,
)
from uavoran.wire.query import request, upload


def test_a_mission_passes_every_hop(system) -> None:
    client, sdl, endpoint = system
    base = untrained_base()
    upload(client, keys.UploadKind.MODELS, model_artifact(base))

    telemetry = collect(client, keys.uav_telemetry("uav-7"), Telemetry)
    statuses = collect(client, keys.uav_mission_status("uav-7"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-7"), MissionResult)
    alive = client.liveliness()
    with UavAgent(
        client_settings(endpoint, UavSettings, uav_id="uav-7", uav_action_deadline_ms=20),
        finetune_overrides=FINETUNE,
    ):
        assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-7")))) == 1)
        mission = Mission(
            mission_id="m-1",
            uav_id="uav-7",
            scenario="env2",
            base_model_id=base.model_id,
            finetune_episodes=24,
        )
        mission.target.x_m, mission.target.y_m = 1500.0, 1500.0
        codec.put(client, keys.uav_mission("uav-7"), mission)
        assert wait_until(lambda: bool(results), timeout_s=300)
        ended = (MissionStatus.PHASE_COMPLETED, MissionStatus.PHASE_NOT_REACHED)
        assert wait_until(lambda: statuses and statuses[-1].phase in ended), [
            (MissionStatus.Phase.Name(s.phase), s.detail) for s in statuses
        ]

    result = results[0]
    # completed only when the flight reached its target
    final = MissionStatus.PHASE_COMPLETED if result.reached else MissionStatus.PHASE_NOT_REACHED
    assert statuses[-1].phase == final and statuses[-1].step == result.steps
    phases = [s.phase for s in statuses]
    P = MissionStatus
    for phase in (
        P.PHASE_ACCEPTED,
        P.PHASE_DOWNLOADING,
        P.PHASE_FINETUNING,
        P.PHASE_UPLOADING,
        P.PHASE_FLYING,
    ):
        assert phase in phases
    assert phases.index(P.PHASE_UPLOADING) < phases.index(P.PHASE_FLYING)

    # the fine-tuned model is stored with the base as its parent, with its training run; it
    # flew if it passed its promotion gate, else the base did (withheld: never the latest)
    finetuned = result.finetuned_model_id
    stored = request(client, keys.sdl_model(finetuned, weights=False), ModelArtifact)
    assert stored.parent_model_id == base.model_id and stored.scenario == "env2"
    assert stored.withheld == (not result.finetune_promoted)
    assert result.gate_detail.startswith("promoted" if result.finetune_promoted else "withheld")
    flew_finetune = result.finetune_promoted or "the fine-tune flies" in result.gate_detail
    assert result.model_id == (finetuned if flew_finetune else base.model_id)
    with sdl.sessions() as session:
        run = reads.training_run(session, result.training_run_id)
        assert run is not None and run.mission_id == "m-1" and run.uav_id == "uav-7"
        assert run.model_id == finetuned and run.episodes >= 24

    # telemetry for every step, consistent with the result
    assert wait_until(lambda: len(telemetry) == result.steps + 1)
    steps = sorted(telemetry, key=lambda t: t.step)
    assert [t.step for t in steps] == list(range(result.steps + 1))
    flown = [(p.x_m, p.y_m) for p in result.trajectory]
    assert [(t.x_m, t.y_m) for t in steps] == flown
    assert steps[-1].reached == result.reached
    assert {t.model_id for t in steps[1:]} == {result.model_id}  # the model that flew
    assert sum(t.local_fallback for t in steps[1:]) == result.local_fallback_actions
    assert result.local_fallback_actions == result.steps and result.xapp_actions == 0
    assert np.isclose(sum(t.outage for t in steps[1:]), result.outage_events)
    assert result.optimal_cost > 0
    if result.reached:  # no flight that arrives beats the planner
        assert result.cost >= result.optimal_cost - 1e-9
    else:  # one that does not flies until S_max
        assert result.steps == TrajectoryCore(default_config("env2").env, 1).max_steps
    assert all(t.energy_wh <= result.energy_wh for t in steps)

    # the SDL stored the mission, the result and every telemetry row
    assert wait_until(lambda: _stored(sdl, "m-1", result.steps + 1))
    with sdl.sessions() as session:
        row = reads.mission_result(session, "m-1")
        assert row is not None and row.steps == result.steps and row.model_id == result.model_id
        assert row.finetuned_model_id == finetuned
        assert row.finetune_promoted == result.finetune_promoted


def _stored(sdl: SharedDataLayer, mission_id: str, samples: int) -> bool:
    with sdl.sessions() as session:
        return (
            reads.mission(session, mission_id) is not None
            and reads.mission_result(session, mission_id) is not None
            and len(reads.telemetry(session, mission_id)) == samples
        )


def test_a_mission_to_a_registered_scenario_gets_it_from_the_sdl(system) -> None:
    client, _sdl, endpoint = system
    base = untrained_base()
    upload(client, keys.UploadKind.MODELS, model_artifact(base))
    upload(client, keys.UploadKind.SCENARIOS, factories.scenario("orleans"))
    assert "orleans" not in registered_names()  # this process knows it only from the SDL

    statuses = collect(client, keys.uav_mission_status("uav-8"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-8"), MissionResult)
    try:
        with UavAgent(
            client_settings(endpoint, UavSettings, uav_id="uav-8", uav_action_deadline_ms=20)
        ):
            alive = client.liveliness()
            assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-8")))) == 1)
            mission = Mission(
                mission_id="m-orleans",
                uav_id="uav-8",
                scenario="orleans",
                base_model_id=base.model_id,
                finetune_episodes=0,
            )
            mission.target.x_m, mission.target.y_m = 500.0, 300.0
            codec.put(client, keys.uav_mission("uav-8"), mission)
            assert wait_until(lambda: bool(results), timeout_s=120), [
                (MissionStatus.Phase.Name(s.phase), s.detail) for s in statuses
            ]
    finally:
        unregister("orleans")
    result = results[0]
    assert result.scenario == "orleans" and result.steps > 0
    flown = np.array([(p.x_m, p.y_m) for p in result.trajectory])
    city = factories.city_map()
    assert city.contains(flown).all() and not city.nofly[tuple(city.to_cell(flown).T)].any()


def test_a_mission_with_a_map_error_flies_the_true_map(system) -> None:
    from uavoran.env.scenarios import get_scenario
    from uavoran.planner import Planner
    from uavoran.radio.map_error import MapError, true_map

    client, _sdl, endpoint = system
    base = untrained_base()
    upload(client, keys.UploadKind.MODELS, model_artifact(base))
    telemetry = collect(client, keys.uav_telemetry("uav-4"), Telemetry)
    results = collect(client, keys.uav_mission_result("uav-4"), MissionResult)
    with UavAgent(client_settings(endpoint, UavSettings, uav_id="uav-4", uav_action_deadline_ms=5)):
        mission = Mission(
            mission_id="m-erred",
            uav_id="uav-4",
            scenario="env2",
            base_model_id=base.model_id,
            finetune_episodes=0,  # the base flies: the flight is what this checks
            map_error_db=10.0,
            map_error_corr_m=100.0,
            map_error_seed=1,
        )
        mission.target.x_m, mission.target.y_m = 1100.0, 1100.0
        codec.put(client, keys.uav_mission("uav-4"), mission)
        assert wait_until(lambda: bool(results), timeout_s=120)
    result = results[0]
    given = get_scenario("env2").radio_map()
    truth = true_map(given, MapError(10.0, 100.0, 1))
    env = default_config("env2").env
    start = np.array([result.trajectory[0].x_m, result.trajectory[0].y_m])
    oracle = Planner(truth, step_m=env.step_m, cost=env.cost).plan(
        start, np.array([1100.0, 1100.0]), env.reach_tolerance_m
    )
    assert result.optimal_cost == oracle.cost  # the optimum on the true map
    assert wait_until(lambda: len(telemetry) == result.steps + 1)
    flown = np.array([[p.x_m, p.y_m] for p in result.trajectory[1:]])
    outage = truth.outage_at(flown).astype(np.float64)
    np.testing.assert_allclose(result.outage_events, outage.sum(), rtol=1e-9)
    steps = sorted(telemetry, key=lambda t: t.step)[1:]
    np.testing.assert_allclose([t.outage for t in steps], truth.outage_at(flown))
    cells = tuple(truth.to_cell(flown).T)
    np.testing.assert_allclose([t.sinr_db for t in steps], truth.sinr_db[cells])
    # what the UAV measured beside what it was given: the map given, and one fading draw
    # each on the true SINR (so the measurements scatter about the truth, not the map)
    np.testing.assert_allclose([t.given_sinr_db for t in steps], given.sinr_db[cells])
    fading = np.array([t.measured_sinr_db - t.sinr_db for t in steps])
    assert len(np.unique(fading)) == len(steps) and np.isfinite(fading).all()
    assert all(t.measured_outage in (True, False) for t in steps)


def test_a_cancelled_mission_stops_where_it_is_and_one_cancelled_early_is_not_flown(
    system,
) -> None:
    client, _sdl, endpoint = system
    base = untrained_base()
    upload(client, keys.UploadKind.MODELS, model_artifact(base))
    telemetry = collect(client, keys.uav_telemetry("uav-3"), Telemetry)
    statuses = collect(client, keys.uav_mission_status("uav-3"), MissionStatus)
    settings = client_settings(
        endpoint, UavSettings, uav_id="uav-3", uav_action_deadline_ms=5, uav_step_interval_ms=50
    )

    def mission(mission_id: str) -> Mission:
        m = Mission(mission_id=mission_id, uav_id="uav-3", scenario="env2", finetune_episodes=0)
        m.base_model_id = base.model_id
        m.start.x_m, m.start.y_m, m.target.x_m, m.target.y_m = 200.0, 200.0, 1500.0, 1500.0
        return m

    def failed(mission_id: str) -> list[MissionStatus]:
        return [
            s
            for s in statuses
            if s.mission_id == mission_id and s.phase == MissionStatus.PHASE_FAILED
        ]

    with UavAgent(settings):
        alive = client.liveliness()
        assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-3")))) == 1)
        codec.put(client, keys.uav_mission("uav-3"), mission("m-long"))
        assert wait_until(lambda: len(telemetry) >= 10, timeout_s=60)
        cancel = MissionCancel(mission_id="m-long", uav_id="uav-3", reason="the operator said so")
        codec.put(client, keys.uav_mission_cancel("uav-3"), cancel)
        assert wait_until(lambda: bool(failed("m-long")), timeout_s=30)
        early = MissionCancel(mission_id="m-early", uav_id="uav-3", reason="changed my mind")
        codec.put(client, keys.uav_mission_cancel("uav-3"), early)
        time.sleep(0.5)
        codec.put(client, keys.uav_mission("uav-3"), mission("m-early"))
        assert wait_until(lambda: bool(failed("m-early")), timeout_s=30)
    assert failed("m-long")[-1].detail == "cancelled: the operator said so"
    assert max(t.step for t in telemetry if t.mission_id == "m-long") < 300  # stopped early
    assert failed("m-early")[-1].detail == "cancelled: changed my mind"
    assert not any(t.mission_id == "m-early" for t in telemetry)
