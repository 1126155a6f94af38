"""A new system: the rApp started on an empty registry with bootstrap on registers the shipped
generalist as the root of missions (by default), or trains ``base`` from scratch as a normal
job and its model lands in the SDL; started before the SDL, it waits for it before it
decides."""

from __future__ import annotations

from pathlib import Path

from services.non_rt_ric.app import NonRtRic
from services.shared_data_layer.app import SharedDataLayer
from tests.support.loopback import zenoh_router
from tests.support.rapp import TINY, finished, poll, running_stack, stack_settings
from uavoran.wire import keys
from uavoran.wire.messages import ModelArtifact
from uavoran.wire.query import request


def test_an_empty_registry_gets_a_base_model(tmp_path: Path) -> None:
    settings = {"rapp_bootstrap_root": "base", "rapp_bootstrap_episodes": 2}
    with running_stack(tmp_path, rapp_bootstrap=True, **settings) as stack:
        listed = poll(stack.http, "/v1/trainings", lambda body: len(body["trainings"]) == 1)
        [job] = listed["trainings"]
        assert (job["origin"], job["kind"], job["scenario"]) == ("bootstrap", "train", "base")
        assert job["max_episodes"] == 2 and job["base_model_id"] is None
        job = poll(stack.http, f"/v1/trainings/{job['id']}", finished)
        assert job["status"] == "completed", job["error"]
        latest = request(stack.zenoh, keys.sdl_model_latest("base", weights=False), ModelArtifact)
        assert latest.model_id == job["model_id"]
        models = stack.http.get("/v1/models", params={"scenario": "base"}).json()["models"]
        assert [m["id"] for m in models] == [job["model_id"]]
        answer = stack.http.post("/v1/missions", json={"uav_id": "uav-1", "scenario": "base"})
        assert answer.status_code == 202 and answer.json()["base_model_id"] == job["model_id"]


def test_the_bootstrap_waits_for_the_sdl_before_deciding(tmp_path: Path) -> None:
    with zenoh_router() as (_router, endpoint):
        settings = stack_settings(
            endpoint,
            tmp_path,
            rapp_bootstrap=True,
            rapp_bootstrap_root="base",
            rapp_bootstrap_episodes=2,
        )
        with NonRtRic(settings, rest=False, training_defaults=TINY) as rapp:
            assert rapp.bootstrap is not None and rapp.trainings is not None
            assert not rapp.bootstrap.wait(timeout_s=1.5)  # no SDL yet: still waiting
            assert rapp.trainings.list() == []
            with SharedDataLayer(settings, rest=False):
                assert rapp.bootstrap.wait(timeout_s=120)
                [job] = rapp.trainings.list()
                assert (job.order.origin, job.order.stages) == ("bootstrap", ("base",))


def test_an_empty_registry_gets_the_generalist_as_its_root(tmp_path: Path) -> None:
    from uavoran.model.generalist import load_model_ref

    shipped = load_model_ref("generalist")
    with running_stack(tmp_path, rapp_bootstrap=True) as stack:
        assert stack.rapp.bootstrap is not None and stack.rapp.bootstrap.wait(timeout_s=120)
        assert stack.rapp.trainings.list() == []  # nothing trained
        latest = request(stack.zenoh, keys.sdl_model_latest(weights=False), ModelArtifact)
        assert latest.model_id == shipped.model_id and latest.parent_model_id == ""
        run = stack.http.get(f"/v1/models/{shipped.model_id}").json()
        assert run["id"] == shipped.model_id
        # listed under its pool of generated cities, a scenario name of its own
        pool = stack.http.get("/v1/models", params={"scenario": shipped.scenario}).json()
        assert [m["id"] for m in pool["models"]] == [shipped.model_id]
        answer = stack.http.post("/v1/missions", json={"uav_id": "uav-1", "scenario": "env2"})
        assert answer.status_code == 202 and answer.json()["base_model_id"] == shipped.model_id
        named = {"uav_id": "uav-2", "scenario": "env2", "base_model_id": "generalist"}
        answer = stack.http.post("/v1/missions", json=named)
        assert answer.status_code == 202 and answer.json()["base_model_id"] == shipped.model_id
