"""Mission outcomes that say what happened, over real Zenoh, a real SDL (SQLite) and, for the
gate, a real xApp: a flight that cannot reach its target ends NOT_REACHED (a warning, the
SDL's /health counts it), and a fine-tune that fails its promotion gate is stored withheld
under its parent while the parent flies and stays the xApp's latest of the scenario."""

from __future__ import annotations

import json
import logging

import pytest

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.storage import reads
from services.uav_oru.app import UavAgent
from services.uav_oru.settings import UavSettings
from tests.support import factories
from tests.support.loopback import client_settings, collect, wait_until
from tests.support.models import FINETUNE, untrained_base
from uavoran.env.scenarios import unregister
from uavoran.model.checkpoint import new_model_id
from uavoran.model.wire import model_artifact
from uavoran.wire import codec, keys
from uavoran.wire.messages import (
    ActionReply,
    ActionRequest,
    Mission,
    MissionResult,
    MissionStatus,
    ModelArtifact,
    ModelRegistered,
    Telemetry,
)
from uavoran.wire.query import request, upload

P = MissionStatus


def phases(statuses: list[MissionStatus]) -> list[tuple[str, str]]:
    return [(P.Phase.Name(s.phase), s.detail) for s in statuses]


def test_a_flight_that_cannot_reach_its_target_ends_not_reached(
    system, caplog: pytest.LogCaptureFixture
) -> None:
    client, sdl, endpoint = system
    base = untrained_base()
    upload(client, keys.UploadKind.MODELS, model_artifact(base))
    short = factories.scenario("shortcity")
    short.max_steps = 3  # 30 m of flight: the target is 400 m away
    upload(client, keys.UploadKind.SCENARIOS, short)

    statuses = collect(client, keys.uav_mission_status("uav-11"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-11"), MissionResult)
    settings = client_settings(endpoint, UavSettings, uav_id="uav-11", uav_action_deadline_ms=20)
    try:
        with caplog.at_level(logging.WARNING, logger="services.uav_oru"), UavAgent(settings):
            alive = client.liveliness()
            assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-11")))) == 1)
            mission = Mission(
                mission_id="m-short",
                uav_id="uav-11",
                scenario="shortcity",
                base_model_id=base.model_id,
                finetune_episodes=0,
            )
            mission.target.x_m, mission.target.y_m = 500.0, 300.0
            codec.put(client, keys.uav_mission("uav-11"), mission)
            assert wait_until(
                lambda: statuses and statuses[-1].phase in (P.PHASE_NOT_REACHED, P.PHASE_FAILED),
                timeout_s=120,
            ), phases(statuses)
    finally:
        unregister("shortcity")

    assert statuses[-1].phase == P.PHASE_NOT_REACHED, phases(statuses)
    assert P.PHASE_COMPLETED not in [s.phase for s in statuses]
    detail = statuses[-1].detail
    assert detail.startswith("not reached: 3 steps flown (S_max 3)") and "short of" in detail
    [result] = results
    assert not result.reached and result.steps == 3 and result.model_id == base.model_id
    assert result.finetuned_model_id == "" and not result.finetune_promoted
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("m-short not reached" in w for w in warnings), warnings

    # the SDL stored it and counts it on /health as a result that did not reach
    assert wait_until(lambda: _result_stored(sdl, "m-short"))
    from services.shared_data_layer.api.routes.health import health

    with sdl.sessions() as session:
        counts = health(session).mission_results
    assert counts == {"reached": 0, "not_reached": 1}


def _result_stored(sdl: SharedDataLayer, mission_id: str) -> bool:
    with sdl.sessions() as session:
        return reads.mission_result(session, mission_id) is not None


def test_a_fine_tune_that_fails_its_gate_is_withheld_and_the_parent_flies(system) -> None:
    client, _sdl, endpoint = system
    # the parent flies straight (the prior) and is the latest model of the city it is sent to
    parent = untrained_base()
    parent.scenario = "gatecity"
    parent.model_id = new_model_id("gatecity", parent.state_dict)
    upload(client, keys.UploadKind.MODELS, model_artifact(parent))
    upload(client, keys.UploadKind.SCENARIOS, factories.scenario("gatecity"))
    events = collect(client, keys.registry_events(), ModelRegistered)

    xapp = NearRtRic(client_settings(endpoint, XappSettings, xapp_port=0), rest=False).start()
    statuses = collect(client, keys.uav_mission_status("uav-12"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-12"), MissionResult)
    telemetry = collect(client, keys.uav_telemetry("uav-12"), Telemetry)
    # a learning rate of 1 wrecks the straight flight in 24 episodes: the fine-tune reaches
    # none of its evaluation episodes, the parent all of them
    broken = {**FINETUNE, "lr": 1.0, "stop_on_convergence": False}
    settings = client_settings(endpoint, UavSettings, uav_id="uav-12", uav_action_deadline_ms=2000)
    try:
        with UavAgent(settings, finetune_overrides=broken):
            alive = client.liveliness()
            assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-12")))) == 1)
            mission = Mission(
                mission_id="m-gate",
                uav_id="uav-12",
                scenario="gatecity",
                base_model_id=parent.model_id,
                finetune_episodes=24,
            )
            mission.target.x_m, mission.target.y_m = 500.0, 300.0
            codec.put(client, keys.uav_mission("uav-12"), mission)
            assert wait_until(lambda: bool(results), timeout_s=400), phases(statuses)
            assert wait_until(
                lambda: statuses[-1].phase in (P.PHASE_COMPLETED, P.PHASE_NOT_REACHED)
            )
        [result] = results
        # the fine-tune is stored, its parent its lineage, withheld with the gate's verdict
        assert result.finetuned_model_id and not result.finetune_promoted
        assert result.model_id == parent.model_id  # the parent flew
        assert result.gate_detail.startswith("withheld, the parent flies"), result.gate_detail
        stored = request(
            client, keys.sdl_model(result.finetuned_model_id, weights=False), ModelArtifact
        )
        assert stored.parent_model_id == parent.model_id and stored.withheld
        gate = json.loads(stored.metrics_json)["gate"]
        assert gate["promoted"] is False and gate["flies_finetune"] is False
        assert gate["parent_success_rate"] > gate["success_rate"]
        flying = [s for s in statuses if s.phase == P.PHASE_FLYING]
        assert flying[0].model_id == parent.model_id and "flying the parent" in flying[0].detail

        # the telemetry says which model flew, and the xApp answered with the parent
        assert wait_until(lambda: len(telemetry) == result.steps + 1)
        moves = [t for t in telemetry if t.step > 0]
        assert {t.model_id for t in moves} == {parent.model_id}
        assert result.xapp_actions > 0

        # the SDL never answers it as the latest of the city; the xApp keeps the parent there
        latest = request(client, keys.sdl_model_latest("gatecity", weights=False), ModelArtifact)
        assert latest.model_id == parent.model_id
        assert wait_until(lambda: any(e.model_id == result.finetuned_model_id for e in events))
        assert next(e for e in events if e.model_id == result.finetuned_model_id).withheld
        reply = request(
            client,
            keys.xapp_action(),
            ActionReply,
            ActionRequest(
                uav_id="uav-12",
                scenario="gatecity",
                observation=[0.0] * parent.spec.obs_dim,
            ),
        )
        assert reply.model_id == parent.model_id
        assert xapp.actions.policies.latest().get("gatecity") == parent.model_id
    finally:
        xapp.stop()
        unregister("gatecity")
