"""What runs in a training worker process, and the messages it sends back.

The parent passes a :class:`JobSpec` (the base model, if any, as safetensors bytes, and the
registered scenarios the job flies, which the worker registers again) and a queue; the
worker trains each stage (Algorithm 1: every stage after the first, or every stage when a
base model is given, warm-starts from the model before it) and sends
:class:`Progress` while it trains, one :class:`StageDone` per stage (the ``ModelArtifact``
and ``TrainingRecord`` as protobuf bytes, ready to upload), then :class:`Finished` or
:class:`Failed`. Nothing holding a tensor crosses the process boundary. On a Ray cluster the
same job is a task, :func:`stream`, which yields those messages.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from multiprocessing.queues import Queue
from queue import SimpleQueue
from typing import Any

from services.runtime import setup_logging
from uavoran.agent.config import TrainConfig
from uavoran.agent.record import Evaluation
from uavoran.agent.trainer import TrainProgress, train
from uavoran.agent.transfer import default_config, scenario_config, transfer_config
from uavoran.agent.wire import training_record
from uavoran.env.scenarios import import_registered
from uavoran.model.checkpoint import SavedModel, model_from_bytes
from uavoran.model.wire import model_artifact

log = logging.getLogger(__name__)

PROGRESS_INTERVAL_S = 0.5
"""Least time between two progress messages of a stage (evaluations are always sent)."""


@dataclass(frozen=True)
class JobSpec:
    """A training job as the worker runs it.

    Attributes:
        job_id: the job's id; stage ``i`` (from 1) stores its run as ``{job_id}-{i}``.
        stages: scenarios in order.
        config: :class:`~uavoran.agent.config.TrainConfig` field overrides of every stage
            (seed, budgets...).
        base_model: safetensors bytes of the model the first stage starts from; None: the
            first stage trains from scratch.
        parent_pid: the rApp's process id (where the spec is made); the worker exits when
            its parent is gone. None on Ray, where the task ends with the rApp's connection.
        scenarios: the registered scenarios among the stages
            (:func:`uavoran.env.scenarios.export_registered`: definitions, maps as ``.npz``
            bytes).
    """

    job_id: str
    stages: tuple[str, ...]
    config: dict[str, Any] = field(default_factory=dict)
    base_model: bytes | None = None
    parent_pid: int | None = field(default_factory=os.getpid)
    scenarios: tuple[dict[str, Any], ...] = ()


@dataclass(frozen=True)
class Progress:
    """Where the current stage stands."""

    job_id: str
    stage: int
    scenario: str
    episodes: int
    max_episodes: int
    train_time_s: float
    latest_evaluation: dict[str, float] | None


@dataclass(frozen=True)
class StageDone:
    """A finished stage: its serialized ``ModelArtifact`` and ``TrainingRecord``."""

    job_id: str
    stage: int
    artifact: bytes
    record: bytes


@dataclass(frozen=True)
class Finished:
    """Every stage is done."""

    job_id: str


@dataclass(frozen=True)
class Failed:
    """The job stopped on an error."""

    job_id: str
    error: str


Message = Progress | StageDone | Finished | Failed


def run_id(job_id: str, stage: int) -> str:
    """The training-run id of stage ``stage`` (from 1) of a job."""
    return f"{job_id}-{stage}"


def run(spec: JobSpec, queue: Queue[Message] | SimpleQueue[Message]) -> None:
    """The worker process: train every stage of ``spec``, reporting on ``queue``."""
    setup_logging()
    try:
        import_registered(list(spec.scenarios))
        parent = model_from_bytes(spec.base_model, "base model") if spec.base_model else None
        # a transfer trains its parent's network (transfer_config), every stage alike
        first = (
            transfer_config(parent, spec.stages[0], **spec.config)
            if parent
            else default_config(spec.stages[0], **spec.config)
        )
        for stage, scenario in enumerate(spec.stages, start=1):
            parent = _train_stage(spec, stage, scenario, first, parent, queue)
    except Exception as exc:
        log.exception("training job %s failed", spec.job_id)
        queue.put(Failed(spec.job_id, f"{type(exc).__name__}: {exc}"))
    else:
        queue.put(Finished(spec.job_id))


def stream(spec: JobSpec) -> Iterator[Message]:
    """The job as a Ray task (a streaming generator): :func:`run` on a thread of the task, its
    messages yielded as they come, the last one :class:`Finished` or :class:`Failed`."""
    messages: SimpleQueue[Message] = SimpleQueue()
    thread = threading.Thread(target=run, args=(spec, messages), name=spec.job_id, daemon=True)
    thread.start()
    while True:
        message = messages.get()
        yield message
        if isinstance(message, Finished | Failed):
            thread.join()
            return


def _train_stage(
    spec: JobSpec,
    stage: int,
    scenario: str,
    first: TrainConfig,
    parent: SavedModel | None,
    queue: Queue[Message] | SimpleQueue[Message],
) -> SavedModel:
    config = scenario_config(first, scenario)
    last_sent = 0.0
    last_evaluation: Evaluation | None = None

    def on_progress(progress: TrainProgress) -> None:
        nonlocal last_sent, last_evaluation
        if spec.parent_pid is not None and os.getppid() != spec.parent_pid:
            # the rApp died (SIGKILL): do not train for nobody
            log.warning("job %s: the rApp is gone; the worker stops", spec.job_id)
            os._exit(1)
        now = time.monotonic()
        if progress.latest is last_evaluation and now - last_sent < PROGRESS_INTERVAL_S:
            return
        last_sent, last_evaluation = now, progress.latest
        latest = progress.latest.to_dict() if progress.latest is not None else None
        queue.put(
            Progress(
                spec.job_id,
                stage,
                scenario,
                progress.episodes,
                progress.max_episodes,
                progress.train_time_s,
                latest,
            )
        )

    log.info("job %s stage %d: training in %s", spec.job_id, stage, scenario)
    result = train(config, parent, progress=False, on_progress=on_progress)
    record = training_record(result, run_id(spec.job_id, stage))
    artifact = model_artifact(result.model)
    queue.put(
        StageDone(spec.job_id, stage, artifact.SerializeToString(), record.SerializeToString())
    )
    return result.model
