"""No training is silently lost across rApp restarts: a finished job comes back as it was
(its stages included), and a job a crashed rApp left running comes back failed, saying why."""

from __future__ import annotations

import json

from services.non_rt_ric.core.journal import TRAININGS_JOURNAL
from tests.support.rapp import finished, poll, running_stack


def test_jobs_survive_a_restart_and_lost_ones_are_marked_failed(tmp_path) -> None:
    with running_stack(tmp_path) as stack:
        accepted = stack.http.post("/v1/trainings", json={"scenario": "env2", "seed": 1})
        assert accepted.status_code == 202, accepted.text
        job_id = accepted.json()["id"]
        before = poll(stack.http, f"/v1/trainings/{job_id}", finished)
        assert before["status"] == "completed", before["error"]
    # a crash in the middle of a training leaves the journal saying "running"
    journal = tmp_path / TRAININGS_JOURNAL
    entries = [json.loads(line) for line in journal.read_text().splitlines()]
    lost = {**entries[-1], "id": "train-lost", "status": "running", "stages": []}
    lost["finished_unix_ms"] = None
    with journal.open("a") as f:
        f.write(json.dumps(lost) + "\n")
        f.write('{"id": "train-half-writ')  # and maybe half a line
    with running_stack(tmp_path) as stack:
        after = stack.http.get(f"/v1/trainings/{job_id}").json()
        failed = stack.http.get("/v1/trainings/train-lost").json()
        listed = [job["id"] for job in stack.http.get("/v1/trainings").json()["trainings"]]
    assert after["status"] == "completed"
    assert [s["model_id"] for s in after["stages"]] == [s["model_id"] for s in before["stages"]]
    assert after["stages"][0]["metrics"] == before["stages"][0]["metrics"]
    assert failed["status"] == "failed" and "lost: the rApp stopped" in failed["error"]
    assert {job_id, "train-lost"} <= set(listed)
