"""``/v1/trainings``: training jobs (from scratch, transfer, Algorithm 1 chains)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response, status

from services.non_rt_ric.api.deps import RequireToken, TrainingsDep
from services.non_rt_ric.api.schemas.trainings import (
    StageCurve,
    Training,
    TrainingAccepted,
    TrainingCurves,
    TrainingList,
    TrainingRequest,
)
from services.non_rt_ric.bus.registry import NotStored, Unusable
from services.non_rt_ric.core import scenarios
from services.non_rt_ric.training.jobs import Job, TrainingJobs

router = APIRouter(prefix="/v1/trainings", tags=["trainings"])


@router.post("", status_code=status.HTTP_202_ACCEPTED, dependencies=RequireToken)
def start_training(
    body: TrainingRequest, trainings: TrainingsDep, response: Response
) -> TrainingAccepted:
    """Queue a job; it runs in a worker process, and each stage's model and training run
    are stored in the SDL. 422 if a scenario is unknown or the base model is not stored or
    not usable."""
    for name in (body.scenario, *body.chain):
        scenarios.resolve(name)
    try:
        job = trainings.submit(body.order())
    except (NotStored, Unusable) as exc:
        raise HTTPException(status_code=422, detail=f"base model: {exc}") from None
    response.headers["Location"] = f"{router.prefix}/{job.id}"
    return TrainingAccepted(id=job.id, status=job.status)


@router.get("")
def list_trainings(trainings: TrainingsDep) -> TrainingList:
    """Every job of this rApp, newest first."""
    return TrainingList(trainings=[Training.of(job) for job in trainings.list()])


@router.get("/{job_id}")
def get_training(job_id: str, trainings: TrainingsDep) -> Training:
    """One job: status, progress, and the Table I metrics of each stored stage."""
    return Training.of(_job(trainings, job_id))


@router.get("/{job_id}/curves")
def get_curves(job_id: str, trainings: TrainingsDep) -> TrainingCurves:
    """The learning curve (return, steps, reached, outage, epsilon, cumulative energy and
    time per episode) of each stored stage of a job."""
    job = _job(trainings, job_id)
    return TrainingCurves(
        id=job.id, status=job.status, stages=[StageCurve.of(s) for s in job.stages]
    )


def _job(trainings: TrainingJobs, job_id: str) -> Job:
    job = trainings.get(job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"training job {job_id!r} is unknown")
    return job
