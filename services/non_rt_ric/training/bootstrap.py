"""The root of the lineage: when the rApp starts on an empty registry it registers the
shipped generalist (with its training record), or with ``root="base"`` queues a normal
training job of ``base`` from scratch, so that a new system can fly missions without a
manual step. It first waits for the Shared Data Layer to answer (an unanswered query says
nothing about the registry)."""

from __future__ import annotations

import logging
import threading
import time

from services.non_rt_ric.bus.registry import NotStored, Registry
from services.non_rt_ric.training.jobs import TrainingJobs, TrainingOrder
from uavoran.agent.wire import model_record
from uavoran.model.generalist import NAME as GENERALIST
from uavoran.model.generalist import load_model_ref
from uavoran.model.wire import model_artifact
from uavoran.wire.errors import WireError

log = logging.getLogger(__name__)

WAIT_S = 120.0
"""How long the bootstrap waits for the SDL to answer before it gives up [s]."""
RETRY_S = 1.0
"""Pause between two attempts [s]."""


class Bootstrap:
    """Registers the generalist, or queues a ``base`` training of ``episodes`` episodes, if the
    registry holds no model.

    Args:
        registry: the SDL's registry.
        trainings: where a ``base`` job goes.
        episodes: its episode budget.
        root: ``"generalist"`` (register the shipped planning generalist) or ``"base"``
            (train it).
        wait_s: how long to wait for the SDL to answer [s].
    """

    def __init__(
        self,
        registry: Registry,
        trainings: TrainingJobs,
        episodes: int,
        *,
        root: str = "generalist",
        wait_s: float = WAIT_S,
    ) -> None:
        self._registry = registry
        self._trainings = trainings
        self._episodes = episodes
        self._root = root
        self._wait_s = wait_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rapp-bootstrap", daemon=True)

    def start(self) -> Bootstrap:
        """Decide in the background; returns self."""
        self._thread.start()
        return self

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until the bootstrap has decided (queued a job, found models, or gave up);
        whether it has."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def stop(self) -> None:
        """Stop waiting (a job already queued stays queued)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self) -> None:
        deadline = time.monotonic() + self._wait_s
        attempt = 0
        while not self._stop.is_set():
            attempt += 1
            try:
                latest = self._registry.latest()
            except NotStored:
                if self._root == "generalist":
                    self._register_generalist()
                    return
                order = TrainingOrder(
                    stages=("base",), max_episodes=self._episodes, origin="bootstrap"
                )
                job = self._trainings.submit(order)
                log.info(
                    "the registry is empty: bootstrap training %s of 'base' queued (%d episodes)",
                    job.id,
                    self._episodes,
                )
                return
            except WireError as exc:
                if time.monotonic() >= deadline:
                    log.warning(
                        "no bootstrap training: the Shared Data Layer did not answer within "
                        "%g s (%s)",
                        self._wait_s,
                        exc,
                    )
                    return
                level = logging.INFO if attempt == 1 else logging.DEBUG
                log.log(level, "waiting for the Shared Data Layer to answer: %s", exc)
                self._stop.wait(RETRY_S)
            else:
                log.info("the registry holds models (latest %s): no bootstrap", latest.model_id)
                return

    def _register_generalist(self) -> None:
        """Upload the shipped generalist and its training record (acknowledged uploads)."""
        model = load_model_ref(GENERALIST)
        try:
            self._registry.upload_model(model_artifact(model))
            self._registry.upload_training(model_record(model, f"pretrain-{model.model_id}"))
        except WireError as exc:
            log.warning("the registry is empty and the generalist was not stored: %s", exc)
            return
        log.info("the registry is empty: the generalist %s is the root model", model.model_id)
