"""Greedy actions for requests: the policy of a request (cached, or fetched from the SDL in
the background), for a planning model its scenario's map (loaded in the background on first
use), and its observation queued on the batcher. Both the Zenoh queryable and the REST API
answer through one :class:`Actions`."""

from __future__ import annotations

from concurrent.futures import Future
from functools import partial
from typing import TYPE_CHECKING, cast

import numpy as np

from services.near_rt_ric.inference.batcher import Batcher, Decision
from services.near_rt_ric.inference.errors import ActionError, Stopping
from services.near_rt_ric.inference.maps import MapKey, MapState, ScenarioMaps
from services.near_rt_ric.inference.policies import PolicyStore

if TYPE_CHECKING:
    from services.near_rt_ric.inference.batcher import Policy
    from uavoran.model.planning import PlanningPolicy


class Actions:
    """Requests in, futures of :class:`~services.near_rt_ric.inference.batcher.Decision` out."""

    def __init__(self, policies: PolicyStore, batcher: Batcher, maps: ScenarioMaps) -> None:
        self.policies = policies
        self.maps = maps
        self._batcher = batcher

    def submit(
        self,
        scenario: str,
        model_id: str | None,
        observation: np.ndarray | MapState,
        map_version: int = 0,
    ) -> Future[Decision]:
        """The greedy action for ``observation`` (a flat model's float32 vector of shape
        ``(obs_dim,)``, or a planning model's :class:`MapState`, planned on the scenario's
        map or version ``map_version`` of its fused map) of model ``model_id``, or of the
        latest model of ``scenario`` when None. Never blocks; the future fails with an
        :class:`~services.near_rt_ric.inference.errors.ActionError`."""
        decision: Future[Decision] = Future()
        where = MapKey(scenario, map_version)
        policy = self.policies.lookup(scenario, model_id)
        if policy is not None:
            self._queue(where, observation, decision, policy)
            return decision
        try:
            fetched = self.policies.fetch(scenario, model_id)
        except ActionError as exc:
            decision.set_exception(exc)
            return decision
        fetched.add_done_callback(partial(self._fetched, where, observation, decision))
        return decision

    def _queue(
        self,
        where: MapKey,
        observation: np.ndarray | MapState,
        decision: Future[Decision],
        policy: Policy,
    ) -> None:
        """Queue the observation on the batcher; a planning model's waits for its map."""
        if not getattr(policy, "reads_map", False):
            self._batcher.submit(policy, observation, decision)
            return
        planning = cast("PlanningPolicy", policy)
        rasters = self.maps.lookup(where, planning.step_m)
        if rasters is not None:
            self._planned(planning, observation, decision, rasters)
            return
        try:
            loaded = self.maps.load(where, planning.step_m)
        except ActionError as exc:
            decision.set_exception(exc)
            return
        loaded.add_done_callback(partial(self._loaded, planning, observation, decision))

    def _planned(
        self,
        policy: PlanningPolicy,
        observation: np.ndarray | MapState,
        decision: Future[Decision],
        rasters: object,
    ) -> None:
        """Queue a planning request once its (map, target) is planned (at once if it is)."""
        if not isinstance(observation, MapState):  # the batcher refuses it
            self._batcher.submit(policy, observation, decision, rasters)
            return
        try:
            planned = self.maps.plan(policy, rasters, observation)
        except ActionError as exc:
            decision.set_exception(exc)
            return
        if planned is None:
            self._batcher.submit(policy, observation, decision, rasters)
            return
        queue = partial(self._batcher.submit, policy, observation, decision, rasters)
        planned.add_done_callback(lambda done: _passed_on(decision, done) and queue())

    def _fetched(
        self,
        where: MapKey,
        observation: np.ndarray | MapState,
        decision: Future[Decision],
        fetched: Future[Policy],
    ) -> None:
        """Once the policy is fetched, queue the observation (or pass the failure on)."""
        if _passed_on(decision, fetched):
            self._queue(where, observation, decision, fetched.result())

    def _loaded(
        self,
        policy: PlanningPolicy,
        observation: np.ndarray | MapState,
        decision: Future[Decision],
        loaded: Future,
    ) -> None:
        """Once the scenario's map is loaded, plan and queue (or pass the failure on)."""
        if _passed_on(decision, loaded):
            self._planned(policy, observation, decision, loaded.result())


def _passed_on(decision: Future[Decision], done: Future) -> bool:
    """Whether ``done`` succeeded and ``decision`` still waits; its failure is passed on."""
    if decision.cancelled():  # the caller gave up
        return False
    if done.cancelled():
        decision.set_exception(Stopping("the xApp is stopping"))
    elif (error := done.exception()) is not None:
        decision.set_exception(error)
    else:
        return True
    return False
