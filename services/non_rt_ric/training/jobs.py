"""Training jobs: orders queue up, run one at a time (by default) in a spawned worker
process each (or, given a Ray cluster, a Ray task each), report progress over a queue, and
the model and training record of every finished stage are uploaded (acknowledged) to the
Shared Data Layer, which then announces the model on its own.

One dispatcher thread owns the workers: it starts queued jobs, reads the queue, uploads,
and notices a worker that died without a word. With a :class:`Journal`, every change of
a job is journaled, and jobs a previous rApp left queued or running (it died) come back
failed. Jobs the rApp had in hand when it was stopped (Ctrl-C, SIGTERM) end ``interrupted``:
nothing failed; a bootstrap interrupted is queued again by the next start's bootstrap.
"""

from __future__ import annotations

import copy
import logging
import multiprocessing
import queue
import threading
import time
import uuid
from collections import Counter, deque
from dataclasses import asdict, dataclass, field, replace
from enum import StrEnum
from multiprocessing.process import BaseProcess
from queue import SimpleQueue
from typing import Literal

from services.non_rt_ric.bus.registry import Registry
from services.non_rt_ric.core.config import TrainingDefaults
from services.non_rt_ric.core.journal import Journal, decode_message, encode_message
from services.non_rt_ric.training import worker
from services.non_rt_ric.training.on_ray import RayCluster, RayJob
from uavoran.env.scenarios import export_registered
from uavoran.wire.codec import parse
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ModelArtifact, TrainingRecord

log = logging.getLogger(__name__)

POLL_S = 0.2
"""How long the dispatcher waits for a worker's message before it looks at the workers [s]."""
STOP_TIMEOUT_S = 10.0
"""How long a terminated worker may take to exit before it is killed [s]."""


def now_ms() -> int:
    """Now [ms since the Unix epoch]."""
    return int(time.time() * 1e3)


class JobStatus(StrEnum):
    """Where a job is: ``queued`` -> ``running`` -> ``completed``, ``failed``, or
    ``interrupted`` (the rApp was stopped while it was queued or running)."""

    QUEUED = "queued"
    RUNNING = "running"
    COMPLETED = "completed"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class TrainingOrder:
    """What a job trains.

    Attributes:
        stages: scenarios in order; more than one is the continual-transfer chain
            (Algorithm 1), each stage warm-started from the one before.
        base_model_id: the stored model the first stage warm-starts from; None: the first
            stage trains from scratch.
        seed: seeds every stage.
        max_episodes, num_envs, eval_episodes: budgets of each stage; None takes the
            service's :class:`TrainingDefaults`.
        stop_on_convergence: a stage stops at its first converged evaluation.
        origin: ``"request"`` (REST) or ``"bootstrap"`` (the rApp's first ``base`` model).
    """

    stages: tuple[str, ...]
    base_model_id: str | None = None
    seed: int = 0
    max_episodes: int | None = None
    num_envs: int | None = None
    eval_episodes: int | None = None
    stop_on_convergence: bool = True
    origin: str = "request"

    def resolved(self, defaults: TrainingDefaults) -> TrainingOrder:
        """The order with every budget it leaves out taken from ``defaults``."""
        return replace(
            self,
            max_episodes=self.max_episodes or defaults.max_episodes,
            num_envs=self.num_envs or defaults.num_envs,
            eval_episodes=self.eval_episodes or defaults.eval_episodes,
        )

    def config(self) -> dict[str, object]:
        """The :class:`~uavoran.agent.config.TrainConfig` overrides of every stage."""
        return {
            "seed": self.seed,
            "max_episodes": self.max_episodes,
            "num_envs": self.num_envs,
            "eval_episodes": self.eval_episodes,
            "stop_on_convergence": self.stop_on_convergence,
        }


@dataclass
class StageResult:
    """A stage trained and stored: its run id, model, parent and training record."""

    stage: int
    scenario: str
    run_id: str
    model_id: str
    parent_model_id: str | None
    record: TrainingRecord


@dataclass
class Job:
    """A training job as the API shows it (copies; the dispatcher owns the originals)."""

    id: str
    order: TrainingOrder
    status: JobStatus = JobStatus.QUEUED
    created_unix_ms: int = field(default_factory=now_ms)
    started_unix_ms: int | None = None
    finished_unix_ms: int | None = None
    progress: worker.Progress | None = None
    stages: list[StageResult] = field(default_factory=list)
    error: str | None = None

    @property
    def kind(self) -> Literal["train", "transfer", "chain"]:
        """``train`` (from scratch), ``transfer`` (from a base model) or ``chain``."""
        if len(self.order.stages) > 1:
            return "chain"
        return "transfer" if self.order.base_model_id else "train"


class TrainingJobs:
    """The rApp's training jobs.

    Args:
        registry: where base models come from and results go.
        defaults: budgets of orders that leave them out.
        max_parallel: workers running at once (training is CPU-bound: one by default).
        journal: where jobs are journaled, and recovered from at start (None: in memory only).
        ray_address: a Ray cluster to run the jobs on, one task each
            (:mod:`services.non_rt_ric.training.on_ray`), instead of local worker processes;
            as many run at once as ``max_parallel`` allows.
    """

    def __init__(
        self,
        registry: Registry,
        defaults: TrainingDefaults | None = None,
        *,
        max_parallel: int = 1,
        journal: Journal | None = None,
        ray_address: str | None = None,
    ) -> None:
        self._registry = registry
        self._journal = journal
        self._defaults = defaults or TrainingDefaults()
        self._max_parallel = max_parallel
        self._context = multiprocessing.get_context("spawn")
        self._ray = RayCluster(ray_address) if ray_address else None
        # a Ray job's messages come from a thread of this process
        self._queue: multiprocessing.Queue[worker.Message] | SimpleQueue[worker.Message] = (
            SimpleQueue() if self._ray else self._context.Queue()
        )
        self._jobs: dict[str, Job] = {}
        self._specs: dict[str, worker.JobSpec] = {}
        self._pending: deque[str] = deque()
        self._workers: dict[str, BaseProcess | RayJob] = {}
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._dispatch, name="rapp-trainings", daemon=True)
        if journal is not None:
            self._recover(journal)

    def _recover(self, journal: Journal) -> None:
        """Jobs of earlier runs: finished ones as they were, unfinished ones failed."""
        for entry in journal.replay():
            job = Job(
                id=entry["id"],
                order=TrainingOrder(
                    **{**entry["order"], "stages": tuple(entry["order"]["stages"])}
                ),
                status=JobStatus(entry["status"]),
                created_unix_ms=entry["created_unix_ms"],
                started_unix_ms=entry["started_unix_ms"],
                finished_unix_ms=entry["finished_unix_ms"],
                error=entry["error"],
            )
            for stage in entry["stages"]:
                record = decode_message(TrainingRecord, stage.pop("record"))
                if record is not None:
                    job.stages.append(StageResult(**stage, record=record))
            self._jobs[job.id] = job
            if job.status in (JobStatus.QUEUED, JobStatus.RUNNING):
                self._fail(
                    job.id,
                    f"lost: the rApp stopped while the job was {job.status.value} "
                    f"(stages stored before that are in the registry); submit it again",
                )
        if self._jobs:
            log.info("training journal: %d earlier job(s) recovered", len(self._jobs))

    def _journal_job(self, job: Job) -> None:
        """Append ``job``'s state to the journal (call with the lock held)."""
        if self._journal is None:
            return
        stages = [
            {
                **{k: v for k, v in asdict(s).items() if k != "record"},
                "record": encode_message(s.record),
            }
            for s in job.stages
        ]
        self._journal.append(
            {
                "id": job.id,
                "order": asdict(job.order),
                "status": job.status.value,
                "created_unix_ms": job.created_unix_ms,
                "started_unix_ms": job.started_unix_ms,
                "finished_unix_ms": job.finished_unix_ms,
                "error": job.error,
                "stages": stages,
            }
        )

    def start(self) -> TrainingJobs:
        """Start the dispatcher (joining the Ray cluster first, if there is one); returns self.

        Raises:
            RuntimeError: the Ray cluster did not answer.
        """
        if self._ray is not None:
            self._ray.connect()
        self._thread.start()
        return self

    def submit(self, order: TrainingOrder) -> Job:
        """Queue a job. The base model, if any, is fetched (and checked) now.

        Raises:
            NotStored: the base model is not in the registry.
            Unusable: its weights do not match their SHA-256 or are not a uav-oran model.
            WireError: the SDL did not answer, or refused.
            RuntimeError: the jobs are stopped.
        """
        if self._stopping.is_set():
            raise RuntimeError("training jobs are stopped: nothing would run this one")
        order = order.resolved(self._defaults)
        base = self._registry.weights(order.base_model_id) if order.base_model_id else None
        job = Job(id=f"train-{uuid.uuid4().hex[:12]}", order=order)
        registered = {e["name"]: e for stage in order.stages for e in export_registered(stage)}
        spec = worker.JobSpec(
            job.id,
            order.stages,
            order.config(),
            base.safetensors if base else None,
            scenarios=tuple(registered.values()),
        )
        with self._lock:
            self._jobs[job.id] = job
            self._specs[job.id] = spec
            self._pending.append(job.id)
            self._journal_job(job)
            log.info("training job %s queued: %s %s", job.id, job.kind, list(order.stages))
            return copy.deepcopy(job)

    def get(self, job_id: str) -> Job | None:
        """A copy of one job, None if unknown."""
        with self._lock:
            job = self._jobs.get(job_id)
            return copy.deepcopy(job) if job is not None else None

    def list(self) -> list[Job]:
        """Copies of every job, newest first."""
        with self._lock:
            return copy.deepcopy(list(reversed(self._jobs.values())))

    def counts(self) -> dict[str, int]:
        """Jobs per status."""
        with self._lock:
            counted = Counter(job.status for job in self._jobs.values())
        return {status.value: counted[status] for status in JobStatus}

    def stop(self) -> None:
        """Stop the dispatcher, terminate the running workers; running and queued jobs end
        ``interrupted``."""
        self._stopping.set()
        if self._thread.is_alive():
            self._thread.join()
        for job_id in list(self._workers):
            self._terminate(job_id)
            self._fail(
                job_id,
                "stopped: the rApp shut down while the job ran; submit it again",
                JobStatus.INTERRUPTED,
            )
        with self._lock:
            pending, self._pending = list(self._pending), deque()
            self._specs.clear()
        for job_id in pending:
            self._fail(
                job_id,
                "stopped: the rApp shut down before the job ran; submit it again",
                JobStatus.INTERRUPTED,
            )
        if self._ray is not None:
            self._ray.close()
        else:
            assert not isinstance(self._queue, SimpleQueue)  # without Ray: the processes' queue
            self._queue.close()
            self._queue.cancel_join_thread()

    # ------------------------------------------------------------------ dispatcher thread
    def _dispatch(self) -> None:
        while not self._stopping.is_set():
            try:
                self._launch()
                try:
                    message = self._queue.get(timeout=POLL_S)
                except queue.Empty:
                    pass
                else:
                    self._handle(message)
                self._reap()
            except Exception:
                log.exception("training dispatcher: unexpected failure (going on)")

    def _launch(self) -> None:
        while len(self._workers) < self._max_parallel:
            with self._lock:
                if not self._pending:
                    return
                job_id = self._pending.popleft()
                spec = self._specs.pop(job_id)
            if self._ray is not None:
                assert isinstance(self._queue, SimpleQueue)  # with Ray: this process's queue
                process: BaseProcess | RayJob = self._ray.launch(spec, self._queue)
                where = f"on the Ray cluster at {self._ray.address}"
            else:
                process = self._context.Process(
                    target=worker.run, args=(spec, self._queue), name=f"rapp-{job_id}", daemon=True
                )
                process.start()
                where = f"in process {process.pid}"
            self._workers[job_id] = process
            with self._lock:
                job = self._jobs[job_id]
                job.status, job.started_unix_ms = JobStatus.RUNNING, now_ms()
                self._journal_job(job)
            log.info("training job %s running %s", job_id, where)

    def _handle(self, message: worker.Message) -> None:
        with self._lock:
            job = self._jobs.get(message.job_id)
            if job is None or job.status is not JobStatus.RUNNING:
                return  # a message of a job that already failed
            if isinstance(message, worker.Progress):
                job.progress = message
                return
        if isinstance(message, worker.StageDone):
            self._store(message)
        elif isinstance(message, worker.Finished):
            with self._lock:
                job.status, job.finished_unix_ms = JobStatus.COMPLETED, now_ms()
                self._journal_job(job)
            log.info("training job %s completed", message.job_id)
        else:
            self._fail(message.job_id, message.error)

    def _store(self, done: worker.StageDone) -> None:
        """Upload a finished stage's model, then its training record; a refusal fails the
        job (later stages would have no stored parent)."""
        artifact = parse(ModelArtifact, done.artifact)
        record = parse(TrainingRecord, done.record)
        try:
            self._registry.upload_model(artifact)
            self._registry.upload_training(record)
        except WireError as exc:
            self._terminate(done.job_id)
            self._fail(done.job_id, f"stage {done.stage}: the SDL did not store it: {exc}")
            return
        result = StageResult(
            stage=done.stage,
            scenario=artifact.scenario,
            run_id=record.run_id,
            model_id=artifact.model_id,
            parent_model_id=artifact.parent_model_id or None,
            record=record,
        )
        with self._lock:
            self._jobs[done.job_id].stages.append(result)
            self._journal_job(self._jobs[done.job_id])
        log.info(
            "training job %s stage %d stored: model %s (parent %s), run %s",
            done.job_id,
            done.stage,
            result.model_id,
            result.parent_model_id,
            result.run_id,
        )

    def _reap(self) -> None:
        """Join workers that exited; a job whose worker exited without finishing fails."""
        for job_id, process in list(self._workers.items()):
            if process.is_alive():
                continue
            while True:  # what it sent before it exited
                try:
                    self._handle(self._queue.get_nowait())
                except queue.Empty:
                    break
            process.join()
            self._workers.pop(job_id, None)
            self._fail(job_id, f"the training process exited with code {process.exitcode}")
            process.close()

    def _terminate(self, job_id: str) -> None:
        process = self._workers.pop(job_id, None)
        if process is None:
            return
        process.terminate()
        process.join(STOP_TIMEOUT_S)
        if process.is_alive():
            log.warning("training job %s: worker ignored SIGTERM, killing it", job_id)
            process.kill()
            process.join()
        process.close()

    def _fail(self, job_id: str, error: str, status: JobStatus = JobStatus.FAILED) -> None:
        """End a queued or running job ``status`` (failed, or interrupted) with ``error`` (a
        finished one stays as it is)."""
        with self._lock:
            job = self._jobs[job_id]
            if job.status not in (JobStatus.QUEUED, JobStatus.RUNNING):
                return
            job.status, job.error, job.finished_unix_ms = status, error, now_ms()
            self._journal_job(job)
        log.warning("training job %s %s: %s", job_id, status.value, error)
