"""The rApp's training jobs on a Ray cluster (``UAVORAN_RAY_ADDRESS``).

Each job is one Ray task (one CPU, :func:`services.non_rt_ric.training.worker.stream`) that
yields the worker's messages; a thread per job relays them onto the dispatcher's queue. To the
dispatcher a :class:`RayJob` looks like a worker process (alive, exit code, terminate), so the
job journal, progress and the acknowledged uploads to the SDL are the same as with the local
worker. The rApp joins the cluster (it never starts or stops it) and leaves it when it stops;
the cluster's nodes need this project installed.
"""

from __future__ import annotations

import logging
import threading
from contextlib import ExitStack
from dataclasses import replace
from queue import SimpleQueue
from typing import Any

from services.non_rt_ric.training import worker
from uavoran.cluster import cluster_cpus, one_cpu_task, ray_session

log = logging.getLogger(__name__)


class RayCluster:
    """The Ray cluster at ``address`` as the rApp's trainings use it."""

    def __init__(self, address: str) -> None:
        self.address = address
        self._ray: Any = None
        self._task: Any = None
        self._session = ExitStack()

    def connect(self) -> None:
        """Join the cluster (a Ray this process already joined is used as it is).

        Raises:
            RuntimeError: the cluster did not answer.
        """
        try:
            ray = self._session.enter_context(ray_session(self.address, log_to_driver=False))
        except Exception as exc:
            raise RuntimeError(
                f"UAVORAN_RAY_ADDRESS={self.address}: cannot join that Ray cluster: {exc}"
            ) from exc
        self._ray = ray
        self._task = one_cpu_task(ray, worker.stream)
        cpus = cluster_cpus(ray)
        log.info("training jobs go to the Ray cluster at %s (%d CPUs)", self.address, cpus)

    def launch(self, spec: worker.JobSpec, messages: SimpleQueue[worker.Message]) -> RayJob:
        """Submit a job; its messages will arrive on ``messages``."""
        # no parent process to watch there, and its evaluations stay on its one CPU
        spec = replace(spec, parent_pid=None, config={**spec.config, "eval_in_background": False})
        ref = self._task.options(name=spec.job_id).remote(spec)
        return RayJob(self._ray, spec.job_id, ref, messages)

    def close(self) -> None:
        """Leave the cluster (it goes on running)."""
        self._session.close()


class RayJob:
    """A job's task, seen as the dispatcher sees a worker process."""

    def __init__(
        self, ray: Any, job_id: str, ref: Any, messages: SimpleQueue[worker.Message]
    ) -> None:
        self._ray, self.job_id, self._ref, self._messages = ray, job_id, ref, messages
        self.pid = None
        self.exitcode: int | None = None
        self._thread = threading.Thread(target=self._relay, name=f"rapp-ray-{job_id}", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        try:
            for ref in self._ref:
                self._messages.put(self._ray.get(ref))
            self.exitcode = 0
        except Exception as exc:  # the task's error, or a lost worker or node
            cause = getattr(exc, "cause", None) or exc
            error = f"on Ray: {type(cause).__name__}: {cause}".splitlines()[0]
            self._messages.put(worker.Failed(self.job_id, error))
            self.exitcode = 1

    def is_alive(self) -> bool:
        """Whether its messages may still come."""
        return self._thread.is_alive()

    def join(self, timeout: float | None = None) -> None:
        """Wait for its last message."""
        self._thread.join(timeout)

    def terminate(self) -> None:
        """Cancel the task (its worker is killed)."""
        try:
            self._ray.cancel(self._ref, force=True)
        except Exception:
            log.warning("training job %s: Ray did not cancel its task", self.job_id)

    kill = terminate

    def close(self) -> None:
        """Nothing to release."""
