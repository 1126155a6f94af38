"""A new system: the rApp started on an empty registry with bootstrap on trains ``base``
from scratch as a normal job, and its model lands in the SDL."""

from __future__ import annotations

from pathlib import Path

from tests.integration.non_rt_ric.conftest import finished, poll, running_stack
from uavoran.wire import keys
from uavoran.wire.messages import ModelArtifact
from uavoran.wire.query import request


def test_an_empty_registry_gets_a_base_model(tmp_path: Path) -> None:
    with running_stack(tmp_path, rapp_bootstrap=True, rapp_bootstrap_episodes=2) as stack:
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
