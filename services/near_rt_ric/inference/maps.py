"""The maps planning models plan over: each scenario's map (the map its UAVs are given), on the
lattice step of a planning model, loaded on first use and kept.

A planning model's request carries no map, only where the UAV is
(:class:`MapState`): the xApp holds the scenario's map, as the UAV does (a scenario
registered in the Shared Data Layer is fetched from it). Loading a map may take seconds, so it
runs on the executor, like a model download, never on Zenoh's callback threads. A mission's
first request makes its (map, target) planned into a Q table on a planner thread of its own
(:meth:`ScenarioMaps.plan`), so the batcher keeps answering the missions already planned
meanwhile. The simulator
(radio maps, the planner) is imported on the first planning request: an xApp serving flat
models only loads torch and the model package.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import zenoh

from services.near_rt_ric.inference.errors import InvalidRequest
from services.near_rt_ric.inference.inflight import InFlight
from uavoran.errors import UserError
from uavoran.wire import keys
from uavoran.wire.messages import UavState

if TYPE_CHECKING:
    from uavoran.env.wire import SdlScenarios
    from uavoran.model.planning import PlanningPolicy


@dataclass(frozen=True, slots=True)
class MapState:
    """Where a UAV is: what a planning model reads (with its scenario's map).

    Attributes:
        position_xy_m, target_xy_m: the UAV and its target, in the map frame [m].
        last_move: the last move made (-1: none yet).
        tolerance_m: the target counts as reached within this distance [m].
    """

    position_xy_m: tuple[float, float]
    target_xy_m: tuple[float, float]
    last_move: int
    tolerance_m: float

    @classmethod
    def of(cls, state: UavState) -> MapState:
        """The state of a wire ``UavState``; InvalidRequest for values no UAV can be in."""
        numbers = (state.position.x_m, state.position.y_m, state.target.x_m, state.target.y_m)
        if not all(math.isfinite(v) for v in (*numbers, state.reach_tolerance_m)):
            raise InvalidRequest("the UAV state holds NaN or infinite values")
        if not -1 <= state.last_move <= 3:
            raise InvalidRequest(f"last move {state.last_move} is none of -1 (none yet), 0..3")
        if state.reach_tolerance_m < 0:
            raise InvalidRequest(f"reach tolerance {state.reach_tolerance_m:g} m is negative")
        return cls(numbers[:2], numbers[2:], int(state.last_move), float(state.reach_tolerance_m))


@dataclass(frozen=True, slots=True)
class MapKey:
    """Which map a request plans on: a scenario's (``map_version`` 0), or version
    ``map_version`` of its fused map (fetched from the SDL; a version never changes)."""

    scenario: str
    map_version: int = 0

    def __str__(self) -> str:
        return self.scenario if not self.map_version else f"{self.scenario} v{self.map_version}"


class ScenarioMaps:
    """Each scenario's map rasters, by (scenario, lattice step), loaded on ``executor``.

    Args:
        session: where a scenario this xApp does not know is looked for (the SDL's
            registered scenarios).
        executor: where maps are loaded (the xApp's download threads).
    """

    def __init__(self, session: zenoh.Session, executor: Executor) -> None:
        self._session = session
        self._resolver: SdlScenarios | None = None
        self._planner = ThreadPoolExecutor(1, thread_name_prefix="xapp-planner")
        self._loading = InFlight(executor)
        self._planning = InFlight(self._planner)
        self._lock = threading.Lock()
        self._maps: dict[tuple[MapKey, float], object] = {}

    def lookup(self, where: MapKey, step_m: float):
        """The loaded :class:`~uavoran.env.map_observation.MapRasters` of the map ``where``
        on a lattice of ``step_m``; None when it has to be loaded (:meth:`load`)."""
        with self._lock:
            return self._maps.get((where, step_m))

    def load(self, where: MapKey, step_m: float) -> Future:
        """Load the map ``where`` in the background (one load however many wait for it); the
        future fails with InvalidRequest for a scenario nobody knows, or a fused map version
        the SDL does not hold.

        Raises:
            Stopping: the executor is shut down.
        """
        key = (where, step_m)
        return self._loading.submit(key, lambda: self._load(key))

    def plan(self, policy: PlanningPolicy, rasters, state: MapState) -> Future | None:
        """None when ``policy`` has the Q table of ``state``'s (map, target), else the future of
        its build on the planner thread (one build however many requests wait for it).

        Raises:
            InvalidRequest: the UAV or its target is off the map.
            Stopping: the planner is shut down.
        """
        check_inside(rasters, state)
        seen = observe_states(rasters, [state])
        if policy.has_table(seen.keys[0]):
            return None
        return self._planning.submit((policy.model_id, seen.keys[0]), lambda: policy.prepare(seen))

    def close(self) -> None:
        """Stop planning and asking the SDL for scenarios."""
        from uavoran.env.scenarios import remove_resolver

        self._planner.shutdown(wait=True, cancel_futures=True)
        with self._lock:
            resolver, self._resolver = self._resolver, None
        if resolver is not None:
            remove_resolver(resolver)

    def _load(self, key: tuple[MapKey, float]):
        from uavoran.env.map_observation import MapRasters
        from uavoran.env.scenarios import add_resolver, get_scenario
        from uavoran.env.wire import SdlScenarios

        with self._lock:
            if self._resolver is None:
                self._resolver = SdlScenarios(self._session)
                add_resolver(self._resolver)
        where, step_m = key
        try:
            radio_map = get_scenario(where.scenario).radio_map()
        except UserError as exc:
            raise InvalidRequest(f"scenario {where.scenario!r}: {exc}") from None
        if where.map_version:
            radio_map = self._fused(where)
        rasters = MapRasters([radio_map], step_m)
        with self._lock:
            self._maps[key] = rasters
        return rasters

    def _fused(self, where: MapKey):
        """The fused map ``where`` from the SDL; InvalidRequest if it holds no such version."""
        from uavoran.radio.wire import fused_map_from_proto
        from uavoran.wire.errors import RemoteError
        from uavoran.wire.messages import Error, FusedMap
        from uavoran.wire.query import request

        selector = keys.sdl_fused(where.scenario, where.map_version)
        try:
            message = request(self._session, selector, FusedMap)
        except RemoteError as exc:
            if exc.code == Error.CODE_NOT_FOUND:
                raise InvalidRequest(exc.reason) from None
            raise
        return fused_map_from_proto(message)[0]


def check_inside(rasters, state: MapState) -> None:
    """InvalidRequest unless the UAV and its target lie on the scenario's map."""
    x_min, x_max, y_min, y_max = rasters.radio_maps[0].extent_m
    for what, (x, y) in (("position", state.position_xy_m), ("target", state.target_xy_m)):
        if not (x_min <= x <= x_max and y_min <= y <= y_max):
            raise InvalidRequest(
                f"the UAV's {what} ({x:.0f}, {y:.0f}) m lies outside the scenario's map "
                f"[{x_min:.0f}, {x_max:.0f}] x [{y_min:.0f}, {y_max:.0f}] m"
            )


def observe_states(rasters, states: list[MapState]):
    """The map observation of UAVs in ``states`` (one scenario, the first state's tolerance)."""
    return rasters.observe(
        np.array([s.position_xy_m for s in states]),
        np.array([s.target_xy_m for s in states]),
        np.zeros(len(states), dtype=np.int64),
        np.array([s.last_move for s in states]),
        states[0].tolerance_m,
    )
