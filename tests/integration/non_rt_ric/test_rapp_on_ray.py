"""The rApp's trainings on a Ray cluster it did not start (``UAVORAN_RAY_ADDRESS``): a head
started here with ``ray start --head --num-cpus 2``, a training posted to the rApp runs there
as a Ray task, completes, and its model and training run are stored in the SDL; the journal
keeps the job; the head outlives the rApp."""

from __future__ import annotations

import pytest

from services.non_rt_ric.core.journal import TRAININGS_JOURNAL
from services.non_rt_ric.training.on_ray import RayJob
from services.shared_data_layer.storage import reads
from tests.support.loopback import wait_until
from tests.support.rapp import finished, poll, running_stack
from uavoran.model.wire import model_from_artifact
from uavoran.wire import keys
from uavoran.wire.messages import ModelArtifact
from uavoran.wire.query import request

pytestmark = pytest.mark.slow


def test_a_training_runs_on_a_ray_head_the_rapp_did_not_start(ray_head, tmp_path) -> None:
    with running_stack(tmp_path, ray_address=ray_head) as stack:
        jobs = stack.rapp.trainings
        assert jobs is not None
        answer = stack.http.post("/v1/trainings", json={"scenario": "env2", "seed": 3})
        assert answer.status_code == 202, answer.text
        job_id = answer.json()["id"]
        # it runs as a Ray task, not in a local worker process
        assert wait_until(lambda: job_id in jobs._workers or finished(jobs_view(stack, job_id)))
        worker = jobs._workers.get(job_id)
        assert worker is None or isinstance(worker, RayJob)
        job = poll(stack.http, f"/v1/trainings/{job_id}", finished)
        assert job["status"] == "completed", job["error"]
        [stage] = job["stages"]
        assert job["progress"]["episodes"] == stage["episodes"] >= 4
        # stored in the SDL: the model (over Zenoh) and its training run
        artifact = request(stack.zenoh, keys.sdl_model(stage["model_id"]), ModelArtifact)
        model = model_from_artifact(artifact)
        assert (model.scenario, model.parent) == ("env2", None)
        with stack.sdl.sessions() as session:
            run = reads.training_run(session, stage["run_id"])
        assert run is not None and run.model_id == stage["model_id"]
        assert stage["model_id"] in [m["id"] for m in stack.http.get("/v1/models").json()["models"]]
    # the job journal holds it as the local worker's jobs are held
    journal = (tmp_path / TRAININGS_JOURNAL).read_text()
    assert job_id in journal and '"completed"' in journal


def jobs_view(stack, job_id: str) -> dict:
    return stack.http.get(f"/v1/trainings/{job_id}").json()
