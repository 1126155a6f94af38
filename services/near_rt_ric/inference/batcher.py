"""One forward pass for many requests: a worker thread drains every queued observation (up
to ``max_batch``), groups them by policy and runs one ``q_values`` call per group.

There is no waiting window: a request alone is answered at once; batches form by themselves
while the worker is busy, i.e. under load, which is when they pay.
"""

from __future__ import annotations

import logging
import queue
import threading
from concurrent.futures import Future
from dataclasses import dataclass

import numpy as np

from services.near_rt_ric.inference.errors import ActionError, InvalidRequest, Stopping
from uavoran.model.policy import GreedyPolicy

log = logging.getLogger(__name__)

NON_FINITE_Q = "observation outside the model's range: its Q-values are not finite"
"""The refusal of an observation whose values overflow the network."""


@dataclass(frozen=True, slots=True)
class Decision:
    """The greedy action for one observation, and the model that chose it."""

    action: int
    model_id: str
    q_values: np.ndarray
    """Q-value of every action, shape ``(n_actions,)``, float32."""


@dataclass(frozen=True, slots=True)
class _Pending:
    policy: GreedyPolicy
    observation: np.ndarray
    future: Future[Decision]


class Batcher:
    """Answers observations with greedy actions, batched per policy, on one worker thread.

    Args:
        max_batch: most observations one drain of the queue takes (1: no batching, one
            forward pass per request).
    """

    def __init__(self, max_batch: int) -> None:
        if max_batch < 1:
            raise ValueError(f"max_batch must be >= 1, not {max_batch}")
        self._max_batch = max_batch
        self._queue: queue.SimpleQueue[_Pending | None] = queue.SimpleQueue()
        self._accepting = False
        self._gate = threading.Lock()
        self._thread: threading.Thread | None = None
        self._buffers: dict[int, np.ndarray] = {}

    def start(self) -> None:
        """Start the worker thread."""
        with self._gate:
            self._accepting = True
        self._thread = threading.Thread(target=self._run, name="xapp-batcher", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Refuse new observations, answer the queued ones, end the worker."""
        with self._gate:
            if not self._accepting:
                return
            self._accepting = False
            self._queue.put(None)
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def submit(
        self,
        policy: GreedyPolicy,
        observation: np.ndarray,
        future: Future[Decision] | None = None,
    ) -> Future[Decision]:
        """Queue ``observation`` (shape ``(obs_dim,)``) for ``policy``; the future (``future``
        if given) gets the :class:`Decision`, or an ``InvalidRequest`` for an observation of
        the wrong length, with non-finite values or that overflows the network (non-finite
        Q-values), or ``Stopping``."""
        future = Future() if future is None else future
        expected = policy.model.obs_dim
        if observation.shape != (expected,):
            future.set_exception(
                InvalidRequest(
                    f"observation of {observation.size} values: model {policy.model_id} "
                    f"expects {expected}"
                )
            )
            return future
        if not np.isfinite(observation).all():
            future.set_exception(InvalidRequest("observation holds NaN or infinite values"))
            return future
        with self._gate:
            if self._accepting:
                self._queue.put(_Pending(policy, observation, future))
                return future
        future.set_exception(Stopping("the xApp is stopping"))
        return future

    def _run(self) -> None:
        stopping = False
        while not stopping:
            first = self._queue.get()
            if first is None:
                break
            batch = [first]
            while len(batch) < self._max_batch:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    stopping = True
                    break
                batch.append(item)
            self._answer(batch)

    def _answer(self, batch: list[_Pending]) -> None:
        """One forward pass per policy of ``batch``; every future gets its outcome."""
        groups: dict[GreedyPolicy, list[_Pending]] = {}
        for item in batch:
            if item.future.set_running_or_notify_cancel():  # False: the caller gave up
                groups.setdefault(item.policy, []).append(item)
        for policy, items in groups.items():
            try:
                q_values = policy.q_values(self._stack(items, policy.model.obs_dim))
            except Exception:
                log.exception("forward pass of model %s failed", policy.model_id)
                for item in items:
                    item.future.set_exception(ActionError("internal error (see the xApp's log)"))
                continue
            actions = q_values.argmax(axis=1)
            for item, action, q in zip(items, actions.tolist(), q_values, strict=True):
                if np.isfinite(q).all():
                    item.future.set_result(Decision(action, policy.model_id, q))
                else:  # finite inputs far outside the model's range overflow the network
                    item.future.set_exception(InvalidRequest(NON_FINITE_Q))

    def _stack(self, items: list[_Pending], obs_dim: int) -> np.ndarray:
        """The observations of ``items`` as rows of a reused float32 buffer."""
        buffer = self._buffers.get(obs_dim)
        if buffer is None:
            buffer = self._buffers[obs_dim] = np.empty((self._max_batch, obs_dim), np.float32)
        rows = buffer[: len(items)]
        np.stack([item.observation for item in items], out=rows)
        return rows
