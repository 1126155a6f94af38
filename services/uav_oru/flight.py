"""The flight: every step asks the xApp for an action, falls back to the UAV's own model
when no valid answer comes within the deadline, moves, and publishes Telemetry through the
UAV's telemetry publisher (:class:`~services.uav_oru.publishers.UavPublishers`: Zenoh's
advanced publisher, which keeps the UAV's last samples for subscribers that missed them)."""

from __future__ import annotations

import logging
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import zenoh
import zenoh.ext

from services.uav_oru.outbox import Outbox
from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.map_observation import MapObserver
from uavoran.lattice import MOVES
from uavoran.model.planning import PlanningPolicy
from uavoran.model.policy import GreedyPolicy
from uavoran.radio.fusion import measure
from uavoran.radio.radiomap import RadioMap
from uavoran.wire import durable, keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ActionReply, ActionRequest, Telemetry
from uavoran.wire.query import request as request_

log = logging.getLogger(__name__)

LAUNCH_ACTION = -1
"""Telemetry's action at the launch position (no move yet)."""
FIRST_ACTION_WAIT_S = 2.0
"""How long the first step of a flight waits for the xApp [s], whatever the deadline: the UAV
is still at its launch point while the xApp fetches the model, loads the scenario's map and
(a planning model) plans it for the mission's target."""


@dataclass
class FlightLog:
    """What a flight did, step by step (the launch position first in ``positions_xy_m``)."""

    positions_xy_m: list[tuple[float, float]] = field(default_factory=list)
    outages: list[float] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    xapp_actions: int = 0
    local_fallback_actions: int = 0
    reached: bool = False

    @property
    def steps(self) -> int:
        """Moves made."""
        return len(self.actions)

    @property
    def outage_events(self) -> float:
        """Expected outage events: the outage probability summed over the cells entered."""
        return float(np.sum(self.outages))


class ActionSource:
    """The xApp's greedy action for where the UAV is, or the local model's if the xApp does
    not answer within ``deadline_ms`` (the first request: :data:`FIRST_ACTION_WAIT_S`), or
    answers with an error or an invalid action.

    A flat model's request carries the observation vector; a planning model's the UAV's state
    (position, target, last move, reach tolerance), the map being the one the UAV is given
    (the scenario's, or version ``map_version`` of its fused map), which the xApp holds as
    the UAV does (:class:`~uavoran.env.map_observation.MapObserver`).
    """

    def __init__(
        self,
        session: zenoh.Session,
        policy: GreedyPolicy | PlanningPolicy,
        uav_id: str,
        scenario: str,
        deadline_ms: int,
        map_version: int = 0,
    ) -> None:
        self._session, self._policy = session, policy
        self._request = ActionRequest(
            uav_id=uav_id,
            scenario=scenario,
            model_id=policy.model_id,
            deadline_ms=deadline_ms,
            map_version=map_version,
        )
        self._timeout_s = deadline_ms / 1000.0
        self._wait_s = max(self._timeout_s, FIRST_ACTION_WAIT_S)
        if isinstance(policy, PlanningPolicy):
            self._n_actions = len(MOVES)
        else:
            self._n_actions = policy.model.n_actions
        self._observers: dict[int, MapObserver] = {}

    def choose(self, core: TrajectoryCore) -> tuple[int, str, bool]:
        """``(action, model id that chose it, whether the local fallback chose it)`` for the
        first UAV of ``core``."""
        request, policy = self._request, self._policy
        if isinstance(policy, PlanningPolicy):
            seen = self._observer(core).observe(np.array([0]))
            local = lambda: policy.q_values(seen)  # noqa: E731
            state = request.state
            state.position.x_m, state.position.y_m = (float(v) for v in core.pos[0])
            state.target.x_m, state.target.y_m = (float(v) for v in core.target[0])
            state.last_move = int(core.last_move[0])
            state.reach_tolerance_m = core.config.reach_tolerance_m
        else:
            observation = core.observe(np.array([0]))
            local = lambda: policy.q_values(observation)  # noqa: E731
            request.ClearField("observation")
            request.observation.extend(observation[0].tolist())
        try:
            wait_s, self._wait_s = self._wait_s, self._timeout_s
            answer = request_(
                self._session, keys.xapp_action(), ActionReply, request, timeout_s=wait_s
            )
            if 0 <= answer.action < self._n_actions:
                return int(answer.action), answer.model_id, False
            log.warning("xApp answered invalid action %d: local fallback", answer.action)
        except WireError as exc:  # no answer in time, an Error reply, or a broken reply
            log.debug("xApp gave no action (%s): local fallback", exc)
        return int(local().argmax(axis=1)[0]), policy.model_id, True

    def _observer(self, core: TrajectoryCore) -> MapObserver:
        if id(core) not in self._observers:
            self._observers = {id(core): MapObserver(core)}
        return self._observers[id(core)]


class Flight:
    """One UAV flying from ``start_xy_m`` to ``target_xy_m`` in the environment of
    ``env_config``, publishing Telemetry on ``oran/v1/uav/{uav_id}/telemetry``.

    Args:
        session: the UAV's Zenoh session.
        uav_id, mission_id: named in every Telemetry sample.
        env_config: the environment (scenario, observation, tolerance) the model flies in.
        energy_wh: the mission's energy so far [Wh], read for each sample.
        step_interval_ms: wall time of one step [ms]; 0: as fast as the loop runs.
        publisher: the UAV's telemetry publisher, which outlives the flight so its cache
            still answers after the last step.
        outbox: the UAV's outbox, where each sample is written before it is published.
        given_map: the map the UAV is given in place of the scenario's (a fused map).
    """

    def __init__(
        self,
        session: zenoh.Session,
        uav_id: str,
        mission_id: str,
        env_config: EnvConfig,
        energy_wh: Callable[[], float],
        publisher: zenoh.ext.AdvancedPublisher,
        outbox: Outbox,
        step_interval_ms: int = 0,
        given_map: RadioMap | None = None,
    ) -> None:
        self._session = session
        self._interval_s = step_interval_ms / 1000.0
        self._uav_id, self._mission_id = uav_id, mission_id
        self.core = TrajectoryCore(env_config, 1, None if given_map is None else [given_map])
        self._energy_wh = energy_wh
        self._publisher = publisher
        self._outbox = outbox
        self._fading = np.random.default_rng(zlib.crc32(mission_id.encode()))
        """The measurements' fading draws, the same for a mission wherever it is flown."""

    def fly(
        self,
        source: ActionSource,
        start_xy_m: np.ndarray,
        target_xy_m: np.ndarray,
        on_step: Callable[[int], None] | None = None,
    ) -> FlightLog:
        """Fly until the target is reached or S_max steps are taken."""
        core, idx = self.core, np.array([0])
        core.reset(np.random.default_rng(0), idx, start_xy_m, target_xy_m)
        log_ = FlightLog()
        log_.positions_xy_m.append(tuple(core.pos[0]))
        self._publish(0, LAUNCH_ACTION, model_id="", fallback=False, reached=False)
        next_step = time.monotonic()
        while True:
            next_step += self._interval_s
            action, model_id, fallback = source.choose(core)
            out = core.step(np.array([action]))
            log_.actions.append(action)
            log_.outages.append(float(out["outage"][0]))
            log_.positions_xy_m.append(tuple(core.pos[0]))
            log_.local_fallback_actions += fallback
            log_.xapp_actions += not fallback
            log_.reached = bool(out["reached"][0])
            self._publish(log_.steps, action, model_id, fallback, log_.reached)
            if on_step is not None:
                on_step(log_.steps)
            if out["terminated"][0] or out["truncated"][0]:
                return log_
            time.sleep(max(0.0, next_step - time.monotonic()))

    def _publish(
        self, step: int, action: int, model_id: str, fallback: bool, reached: bool
    ) -> None:
        core = self.core
        iy, ix = core.cells(core.pos)
        true_sinr_db = float(core.true_maps[0].sinr_db[iy[0], ix[0]])
        true_outage = float(core.outage_at(core.pos)[0])
        measured_sinr_db, in_outage = measure(
            np.array([true_sinr_db]), np.array([true_outage]), self._fading
        )
        sample = Telemetry(
            uav_id=self._uav_id,
            mission_id=self._mission_id,
            step=step,
            time_unix_ms=int(time.time() * 1e3),
            x_m=float(core.pos[0, 0]),
            y_m=float(core.pos[0, 1]),
            altitude_m=core.radio_map.altitude_m,
            target_x_m=float(core.target[0, 0]),
            target_y_m=float(core.target[0, 1]),
            action=action,
            sinr_db=true_sinr_db,  # what the UAV meets
            outage=true_outage,
            reached=reached,
            energy_wh=self._energy_wh(),
            model_id=model_id,
            local_fallback=fallback,
            given_sinr_db=float(core.radio_map.sinr_db[iy[0], ix[0]]),
            measured_sinr_db=float(measured_sinr_db[0]),
            measured_outage=bool(in_outage[0]),
        )
        self._outbox.add_telemetry(sample)  # on disk before it is on the wire
        durable.publish(self._publisher, sample)
