"""A mission from the shipped (planning) generalist over real Zenoh, a real SDL (SQLite) and a
real xApp: the UAV fine-tunes it by reward alone where the map it is given is wrong, uploads
the fine-tune (the residual reward it learned) and its training record, and flies with the
xApp's actions, which the xApp plans over the scenario's map from the UAV's state alone."""

from __future__ import annotations

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from services.shared_data_layer.storage import reads
from services.uav_oru.app import UavAgent
from services.uav_oru.settings import UavSettings
from tests.support.loopback import client_settings, collect, wait_until
from uavoran.model.generalist import load_model_ref
from uavoran.model.wire import model_artifact, model_from_artifact
from uavoran.wire import codec, keys
from uavoran.wire.messages import Mission, MissionResult, MissionStatus, ModelArtifact, Telemetry
from uavoran.wire.query import request, upload

P = MissionStatus


def test_a_mission_fine_tunes_the_planning_generalist_and_flies_on_the_xapps_actions(
    system,
) -> None:
    client, sdl, endpoint = system
    generalist = load_model_ref("generalist")
    upload(client, keys.UploadKind.MODELS, model_artifact(generalist))
    statuses = collect(client, keys.uav_mission_status("uav-8"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-8"), MissionResult)
    telemetry = collect(client, keys.uav_telemetry("uav-8"), Telemetry)
    xapp = NearRtRic(client_settings(endpoint, XappSettings, xapp_port=0), rest=False).start()
    settings = client_settings(endpoint, UavSettings, uav_id="uav-8", uav_action_deadline_ms=3000)
    try:
        with UavAgent(settings, finetune_overrides={"eval_episodes": 20}):
            alive = client.liveliness()
            assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-8")))) == 1)
            mission = Mission(
                mission_id="m-plan",
                uav_id="uav-8",
                scenario="munich",
                base_model_id=generalist.model_id,
                finetune_episodes=45,  # flown in whole batches of 8: 48
                map_error_db=6.0,
                map_error_corr_m=50.0,
                map_error_seed=3,
            )
            mission.target.x_m, mission.target.y_m = 700.0, 400.0
            codec.put(client, keys.uav_mission("uav-8"), mission)
            assert wait_until(lambda: bool(results), timeout_s=300), [
                (P.Phase.Name(s.phase), s.detail) for s in statuses
            ]
            assert wait_until(lambda: statuses[-1].phase in (P.PHASE_COMPLETED,))
    finally:
        xapp.stop()

    result = results[0]
    assert result.reached and result.cost >= result.optimal_cost - 1e-9
    # every action came from the xApp, which served the model that flew
    assert result.xapp_actions == result.steps and result.local_fallback_actions == 0
    assert wait_until(lambda: len(telemetry) == result.steps + 1)
    assert {t.model_id for t in telemetry if t.step > 0} == {result.model_id}
    progress = [s for s in statuses if s.phase == P.PHASE_FINETUNING and s.episodes_done]
    assert progress and progress[-1].episodes_done == progress[-1].episodes_budget == 48

    # the fine-tune is stored with the generalist as its parent and the residual it learned
    stored = request(client, keys.sdl_model(result.finetuned_model_id), ModelArtifact)
    tuned = model_from_artifact(stored)
    assert tuned.parent == generalist.model_id and tuned.plans and tuned.residuals
    assert tuned.metrics["gate"]["detail"] == result.gate_detail
    assert stored.withheld == (not result.finetune_promoted)
    assert result.model_id == (
        tuned.model_id if tuned.metrics["gate"]["flies_finetune"] else generalist.model_id
    )
    with sdl.sessions() as session:
        run = reads.training_run(session, result.training_run_id)
        assert run is not None and run.mission_id == "m-plan" and run.episodes == 48
        assert run.model_id == tuned.model_id


def test_a_mission_on_a_fused_map_flies_that_version_with_the_xapp_planning_on_it(
    system,
) -> None:
    """The UAV fetches the mission's fused map version from the SDL and flies it (the map it
    is given in every sample, the result naming the version), and the xApp plans on that
    version too: every action is the xApp's. A version the SDL lacks fails the mission."""
    from services.non_rt_ric.bus.twin import PRIOR
    from uavoran.env.scenarios import get_scenario
    from uavoran.radio.wire import grid_to_proto, radiomap_to_proto
    from uavoran.wire.messages import FusedMap

    client, _sdl, endpoint = system
    generalist = load_model_ref("generalist")
    upload(client, keys.UploadKind.MODELS, model_artifact(generalist))
    prediction = get_scenario("munich").radio_map()
    shifted = radiomap_to_proto(prediction)
    shifted.sinr_db.CopyFrom(grid_to_proto(prediction.sinr_db + 3.0))
    shifted.name = "munich"
    fused = FusedMap(scenario="munich", version=1, radio_map=shifted, samples=5)
    fused.std_db.CopyFrom(grid_to_proto(prediction.sinr_db * 0 + 2.0))
    fused.prior_db, fused.prior_corr_m = PRIOR
    upload(client, keys.UploadKind.FUSED_MAPS, fused)
    statuses = collect(client, keys.uav_mission_status("uav-9"), MissionStatus)
    results = collect(client, keys.uav_mission_result("uav-9"), MissionResult)
    telemetry = collect(client, keys.uav_telemetry("uav-9"), Telemetry)
    xapp = NearRtRic(client_settings(endpoint, XappSettings, xapp_port=0), rest=False).start()
    settings = client_settings(endpoint, UavSettings, uav_id="uav-9", uav_action_deadline_ms=3000)
    try:
        with UavAgent(settings):
            alive = client.liveliness()
            assert wait_until(lambda: len(list(alive.get(keys.uav_alive("uav-9")))) == 1)
            for mission_id, version in (("m-fused", 1), ("m-missing", 7)):
                mission = Mission(
                    mission_id=mission_id,
                    uav_id="uav-9",
                    scenario="munich",
                    base_model_id=generalist.model_id,
                    map_version=version,
                )
                mission.target.x_m, mission.target.y_m = 700.0, 400.0
                codec.put(client, keys.uav_mission("uav-9"), mission)
            assert wait_until(lambda: bool(results), timeout_s=300)
            assert wait_until(
                lambda: any(
                    s.mission_id == "m-missing" and s.phase == P.PHASE_FAILED for s in statuses
                ),
                timeout_s=60,
            )
    finally:
        xapp.stop()

    (result,) = results
    assert result.mission_id == "m-fused" and result.map_version == 1
    assert result.xapp_actions == result.steps > 0 and result.local_fallback_actions == 0
    assert wait_until(lambda: len(telemetry) == result.steps + 1)
    for sample in telemetry:  # the map given is the fused one, 3 dB above the prediction
        iy, ix = prediction.to_cell([[sample.x_m, sample.y_m]])[0]
        assert abs(sample.given_sinr_db - (float(prediction.sinr_db[iy, ix]) + 3.0)) < 1e-3
    failed = next(s for s in statuses if s.mission_id == "m-missing" and s.phase == P.PHASE_FAILED)
    assert "no fused map version 7" in failed.detail
