"""Greedy actions for requests: the policy of a request (cached, or fetched from the SDL in
the background) and its observation queued on the batcher. Both the Zenoh queryable and the
REST API answer through one :class:`Actions`."""

from __future__ import annotations

from concurrent.futures import Future
from functools import partial

import numpy as np

from services.near_rt_ric.inference.batcher import Batcher, Decision
from services.near_rt_ric.inference.errors import ActionError, Stopping
from services.near_rt_ric.inference.policies import PolicyStore
from uavoran.model.policy import GreedyPolicy


class Actions:
    """Requests in, futures of :class:`~services.near_rt_ric.inference.batcher.Decision` out."""

    def __init__(self, policies: PolicyStore, batcher: Batcher) -> None:
        self.policies = policies
        self._batcher = batcher

    def submit(
        self, scenario: str, model_id: str | None, observation: np.ndarray
    ) -> Future[Decision]:
        """The greedy action for ``observation`` (float32, shape ``(obs_dim,)``) of model
        ``model_id``, or of the latest model of ``scenario`` when None. Never blocks; the
        future fails with an :class:`~services.near_rt_ric.inference.errors.ActionError`."""
        policy = self.policies.lookup(scenario, model_id)
        if policy is not None:
            return self._batcher.submit(policy, observation)
        decision: Future[Decision] = Future()
        try:
            fetched = self.policies.fetch(scenario, model_id)
        except ActionError as exc:
            decision.set_exception(exc)
            return decision
        fetched.add_done_callback(partial(self._forward, observation, decision))
        return decision

    def _forward(
        self, observation: np.ndarray, decision: Future[Decision], fetched: Future[GreedyPolicy]
    ) -> None:
        """Once the policy is fetched, queue the observation (or pass the failure on)."""
        if decision.cancelled():  # the caller gave up
            return
        if fetched.cancelled():
            decision.set_exception(Stopping("the xApp is stopping"))
        elif (error := fetched.exception()) is not None:
            decision.set_exception(error)
        else:
            self._batcher.submit(fetched.result(), observation, decision)
