"""One forward pass for many requests: a worker thread drains every queued observation (up
to ``max_batch``), groups them by policy and runs one ``q_values`` call per group.

A flat model's request is its observation vector; a planning model's is where the UAV is
(:class:`~services.near_rt_ric.inference.maps.MapState`) with its scenario's map rasters: the
group becomes one map observation, and the planning policy answers from the Q table of each
(map, target), computed on the first request of a flight (on the planner thread,
:meth:`~services.near_rt_ric.inference.maps.ScenarioMaps.plan`) and kept
(:class:`~uavoran.model.planning.PlanningPolicy`).

There is no waiting window: a request alone is answered at once; batches form by themselves
while the worker is busy, i.e. under load, which is when they pay.
"""

from __future__ import annotations

import logging
import queue
import threading
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from services.near_rt_ric.inference.errors import ActionError, InvalidRequest, Stopping
from services.near_rt_ric.inference.maps import MapState, check_inside, observe_states
from uavoran.model.policy import GreedyPolicy

if TYPE_CHECKING:
    from typing import TypeAlias

    from uavoran.model.planning import PlanningPolicy

    Policy: TypeAlias = GreedyPolicy | PlanningPolicy
    """A served model's greedy policy, of either kind (a planning one reads the map:
    ``reads_map``)."""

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
    policy: Policy
    observation: np.ndarray | MapState
    future: Future[Decision]
    rasters: object = None
    """The scenario's :class:`~uavoran.env.map_observation.MapRasters` (a planning request)."""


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
        policy: Policy,
        observation: np.ndarray | MapState,
        future: Future[Decision] | None = None,
        rasters: object = None,
    ) -> Future[Decision]:
        """Queue ``observation`` for ``policy``: a flat model's observation vector (shape
        ``(obs_dim,)``), or a planning model's :class:`MapState` with its scenario's
        ``rasters``. The future (``future`` if given) gets the :class:`Decision`, or an
        ``InvalidRequest`` for a request of the other kind, an observation of the wrong
        length, with non-finite values or that overflows the network (non-finite Q-values), a
        UAV or target off the map, or ``Stopping``."""
        future = Future() if future is None else future
        try:
            _check(policy, observation, rasters)
        except InvalidRequest as exc:
            future.set_exception(exc)
            return future
        with self._gate:
            if self._accepting:
                self._queue.put(_Pending(policy, observation, future, rasters))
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
        """One forward pass per policy (and map) of ``batch``; every future gets its
        outcome."""
        groups: dict[tuple, list[_Pending]] = {}
        for item in batch:
            if item.future.set_running_or_notify_cancel():  # False: the caller gave up
                state = item.observation
                tolerance = state.tolerance_m if isinstance(state, MapState) else None
                groups.setdefault((item.policy, item.rasters, tolerance), []).append(item)
        for (policy, rasters, _), items in groups.items():
            try:
                if rasters is None:
                    flat = cast(GreedyPolicy, policy)
                    q_values = flat.q_values(self._stack(items, flat.model.obs_dim))
                else:
                    q_values = policy.q_values(_map_observation(items, rasters))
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
        np.stack([cast(np.ndarray, item.observation) for item in items], out=rows)
        return rows


def _check(policy: Policy, observation: np.ndarray | MapState, rasters: object) -> None:
    """InvalidRequest unless ``observation`` is what ``policy`` reads, and valid."""
    if getattr(policy, "reads_map", False):
        if not isinstance(observation, MapState):
            raise InvalidRequest(
                f"model {policy.model_id} is a planning model: it reads the UAV's state "
                "(position, target, last move), not an observation vector"
            )
        check_inside(rasters, observation)
        return
    expected = cast(GreedyPolicy, policy).model.obs_dim
    if isinstance(observation, MapState):
        raise InvalidRequest(
            f"model {policy.model_id} reads an observation vector of {expected} values, "
            "not the UAV's state"
        )
    if observation.shape != (expected,):
        raise InvalidRequest(
            f"observation of {observation.size} values: model {policy.model_id} expects {expected}"
        )
    if not np.isfinite(observation).all():
        raise InvalidRequest("observation holds NaN or infinite values")


def _map_observation(items: list[_Pending], rasters):
    """The map observation of a group of planning requests (one scenario, one tolerance)."""
    return observe_states(rasters, [cast(MapState, item.observation) for item in items])
