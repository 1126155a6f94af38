"""Training jobs for real: tiny runs in worker processes while the API keeps answering, their
models and training runs stored in the SDL (checked over Zenoh and in its store), lineage
through transfers and Algorithm 1 chains, base models refused before or while training, and
workers terminated when the rApp stops."""

from __future__ import annotations

import json
import multiprocessing
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

import pytest

from services.shared_data_layer.storage import reads
from tests.support import factories
from tests.support.loopback import wait_until
from tests.support.rapp import Stack, finished, poll, running_stack, stub_model
from uavoran.model.wire import model_from_artifact
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.messages import ModelArtifact, ModelRegistered
from uavoran.wire.query import request, upload

TABLE_I = {
    "convergence_episode",
    "convergence_wall_time_s",
    "episodes_to_95_success",
    "energy_wh",
    "energy_wh_per_km2",
    "final_success_rate",
    "optimality_gap",
}


def run_job(stack: Stack, body: dict[str, Any]) -> dict[str, Any]:
    """POST a training, wait until it is done; the finished job."""
    answer = stack.http.post("/v1/trainings", json=body)
    assert answer.status_code == 202, answer.text
    job_id = answer.json()["id"]
    assert answer.headers["location"] == f"/v1/trainings/{job_id}"
    return poll(stack.http, f"/v1/trainings/{job_id}", finished)


@pytest.fixture(scope="module")
def scratch(stack: Stack) -> dict[str, Any]:
    """A job from scratch in env2, watched while it runs: the job and what the API answered
    while its status was ``running``."""
    answer = stack.http.post("/v1/trainings", json={"scenario": "env2", "seed": 3})
    assert answer.status_code == 202, answer.text
    assert answer.json()["status"] == "queued"
    job_id = answer.json()["id"]
    while_running: list[int] = []

    def done() -> bool:
        job = stack.http.get(f"/v1/trainings/{job_id}").json()
        if job["status"] == "running":
            while_running.append(stack.http.get("/health").status_code)
            while_running.append(stack.http.get("/v1/scenarios/env2").status_code)
        return finished(job)

    assert wait_until(done, timeout_s=300)
    return {"job": stack.http.get(f"/v1/trainings/{job_id}").json(), "answers": while_running}


def test_a_training_runs_in_a_worker_while_the_api_answers(scratch: dict[str, Any]) -> None:
    job = scratch["job"]
    assert job["status"] == "completed", job["error"]
    assert scratch["answers"] and set(scratch["answers"]) == {200}
    assert job["kind"] == "train" and job["origin"] == "request"
    assert (job["scenario"], job["chain"], job["seed"]) == ("env2", [], 3)
    assert (job["max_episodes"], job["num_envs"], job["eval_episodes"]) == (4, 2, 5)
    assert job["started_unix_ms"] <= job["finished_unix_ms"]
    [stage] = job["stages"]
    assert job["progress"]["episodes"] == stage["episodes"] >= 4
    assert job["progress"]["latest_evaluation"]["episode"] == stage["episodes"]
    assert stage["parent_model_id"] is None and job["model_id"] == stage["model_id"]
    assert set(stage["metrics"]) == TABLE_I
    assert stage["energy_measured"] or stage["energy_method"].startswith("estimate")


def test_the_sdl_holds_the_model_and_the_training_run(
    stack: Stack, scratch: dict[str, Any]
) -> None:
    [stage] = scratch["job"]["stages"]
    artifact = request(stack.zenoh, keys.sdl_model(stage["model_id"]), ModelArtifact)
    model = model_from_artifact(artifact)
    assert (model.scenario, model.parent) == ("env2", None)
    with stack.sdl.sessions() as session:
        run = reads.training_run(session, stage["run_id"])
    assert run is not None
    assert (run.model_id, run.scenario, run.episodes) == (
        stage["model_id"],
        "env2",
        stage["episodes"],
    )
    assert run.energy_method == stage["energy_method"]


def test_models_list_detail_and_weights(stack: Stack, scratch: dict[str, Any]) -> None:
    model_id = scratch["job"]["model_id"]
    assert model_id in [m["id"] for m in stack.http.get("/v1/models").json()["models"]]
    env2 = stack.http.get("/v1/models", params={"scenario": "env2"}).json()["models"]
    assert model_id in [m["id"] for m in env2]
    env1 = stack.http.get("/v1/models", params={"scenario": "env1"}).json()["models"]
    assert model_id not in [m["id"] for m in env1]
    detail = stack.http.get(f"/v1/models/{model_id}").json()
    assert [m["id"] for m in detail["lineage"]] == [model_id]
    assert detail["config"]["env"]["scenario"] == "env2"
    assert detail["metrics"]["episodes"] == scratch["job"]["stages"][0]["episodes"]
    weights = stack.http.get(f"/v1/models/{model_id}/weights")
    assert weights.status_code == 200
    assert weights.headers["etag"] == f'"{detail["sha256"]}"'
    assert len(weights.content) == detail["size_bytes"]


def test_a_transfer_records_its_parent(stack: Stack, scratch: dict[str, Any]) -> None:
    base_id = scratch["job"]["model_id"]
    announced: list[ModelRegistered] = []
    subscriber = stack.zenoh.declare_subscriber(
        keys.registry_events(),
        lambda s: announced.append(decode(ModelRegistered, s.payload, s.encoding)),
    )
    try:
        job = run_job(stack, {"scenario": "env1", "base_model_id": base_id, "max_episodes": 2})
        assert job["status"] == "completed", job["error"]
        assert job["kind"] == "transfer" and job["base_model_id"] == base_id
        [stage] = job["stages"]
        assert stage["parent_model_id"] == base_id
        child = model_from_artifact(
            request(stack.zenoh, keys.sdl_model(stage["model_id"]), ModelArtifact)
        )
        assert (child.scenario, child.parent) == ("env1", base_id)
        lineage = stack.http.get(f"/v1/models/{stage['model_id']}").json()["lineage"]
        assert [m["id"] for m in lineage] == [stage["model_id"], base_id]
        assert wait_until(lambda: stage["model_id"] in [e.model_id for e in announced])
        # the fine-tune beside training from scratch in env1 at its own quality, never beside
        # its parent's training in base
        compared = stack.http.get(f"/v1/models/{stage['model_id']}/scratch-reference").json()
        assert compared["finetune"]["scenario"] == "env1"
        assert compared["finetune"]["episodes"] == 2
        assert "base" not in json.dumps(compared["reference"] or {})
        answer = stack.http.get(f"/v1/models/{base_id}/scratch-reference")
        assert answer.status_code == 409
    finally:
        subscriber.undeclare()


def test_a_chain_stores_each_stage_with_its_parent(stack: Stack) -> None:
    job = run_job(stack, {"scenario": "env2", "chain": ["env1"], "max_episodes": 2, "seed": 1})
    assert job["status"] == "completed", job["error"]
    assert job["kind"] == "chain" and job["chain"] == ["env1"]
    first, second = job["stages"]
    assert (first["scenario"], first["parent_model_id"]) == ("env2", None)
    assert (second["scenario"], second["parent_model_id"]) == ("env1", first["model_id"])
    lineage = stack.http.get(f"/v1/models/{second['model_id']}").json()["lineage"]
    assert [m["id"] for m in lineage] == [second["model_id"], first["model_id"]]
    with stack.sdl.sessions() as session:
        runs = [reads.training_run(session, s["run_id"]) for s in (first, second)]
    assert [r.parent_model_id for r in runs] == [None, first["model_id"]]


def test_a_transfer_trains_the_form_of_network_its_base_model_has(stack: Stack) -> None:
    from uavoran.agent.config import model_spec
    from uavoran.agent.transfer import default_config
    from uavoran.env.core import TrajectoryCore
    from uavoran.model.checkpoint import SavedModel
    from uavoran.model.network import build_network
    from uavoran.model.wire import model_artifact

    bare = default_config("env2", straight_prior=False)  # the paper's kind of learner
    obs_dim = TrajectoryCore(bare.env, 1).obs_dim
    spec = model_spec(bare, obs_dim, 4)
    net = build_network(spec)
    base = SavedModel(
        state_dict=net.state_dict(),
        model_id="m-no-prior",
        scenario="env2",
        parent=None,
        spec=spec,
        config=bare.to_dict(),
        metrics={},
    )
    ack = upload(stack.zenoh, keys.UploadKind.MODELS, model_artifact(base))
    job = run_job(stack, {"scenario": "env1", "base_model_id": ack.id, "max_episodes": 2})
    assert job["status"] == "completed", job["error"]
    [stage] = job["stages"]
    child = model_from_artifact(
        request(stack.zenoh, keys.sdl_model(stage["model_id"]), ModelArtifact)
    )
    assert child.parent == ack.id and child.config["network"]["straight_prior"] is False


def test_a_base_model_that_is_not_a_uav_oran_model_is_422(stack: Stack) -> None:
    ack = upload(stack.zenoh, keys.UploadKind.MODELS, factories.artifact("m-foreign"))
    answer = stack.http.post("/v1/trainings", json={"scenario": "env1", "base_model_id": ack.id})
    assert answer.status_code == 422
    assert "not a uav-oran model" in answer.json()["detail"]


def test_a_base_model_that_does_not_fit_fails_the_job_with_the_reason(stack: Stack) -> None:
    ack = upload(stack.zenoh, keys.UploadKind.MODELS, stub_model("m-small", obs_dim=3))
    job = run_job(stack, {"scenario": "env2", "base_model_id": ack.id})
    assert job["status"] == "failed" and job["stages"] == []
    assert "does not fit this environment" in job["error"]


def _worker_of(job_id: str) -> list[BaseProcess]:
    """The live worker process of a job (named after it), if any."""
    return [p for p in multiprocessing.active_children() if p.name == f"rapp-{job_id}"]


def test_stop_terminates_the_running_worker(tmp_path: Path) -> None:
    with running_stack(tmp_path) as stack:
        body = {"scenario": "env2", "max_episodes": 100_000, "stop_on_convergence": False}
        job_id = stack.http.post("/v1/trainings", json=body).json()["id"]
        queued_id = stack.http.post("/v1/trainings", json=body).json()["id"]
        poll(stack.http, f"/v1/trainings/{job_id}", lambda job: job["status"] == "running")
        assert len(_worker_of(job_id)) == 1
        jobs = stack.rapp.trainings
        assert jobs is not None
        stack.rapp.stop()
        assert _worker_of(job_id) == []
        ran, queued = jobs.get(job_id), jobs.get(queued_id)
    assert ran is not None and queued is not None
    # a stop is not a failure: both are interrupted, with what to do about it
    assert (ran.status, queued.status) == ("interrupted", "interrupted")
    assert "submit it again" in (ran.error or "")
    assert "shut down while the job ran" in (ran.error or "")
    assert "before the job ran" in (queued.error or "")
