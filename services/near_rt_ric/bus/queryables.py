"""``oran/v1/xapp/action``: ActionRequest -> ActionReply.

Zenoh's callback thread only decodes the request and queues it; the batcher's thread sends
the reply. A request that cannot be answered (wrong encoding, bytes that do not parse, an
invalid id, an unknown scenario or model, an observation of the wrong length, or of the
other kind than the model reads: a flat model's vector, a planning model's UAV state) gets an
``Error`` reply and is logged, and the xApp keeps serving.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Future
from functools import partial

import numpy as np
import zenoh

from services.near_rt_ric.inference.actions import Actions
from services.near_rt_ric.inference.batcher import Decision
from services.near_rt_ric.inference.errors import ActionError, InvalidRequest
from services.near_rt_ric.inference.maps import MapState
from uavoran.wire import keys
from uavoran.wire.codec import decode, reply, reply_error
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ActionReply, ActionRequest, Error

log = logging.getLogger(__name__)


class ActionQueryable:
    """The handler of the action queryable over one :class:`Actions`."""

    def __init__(self, actions: Actions) -> None:
        self._actions = actions

    def declare(self, session: zenoh.Session) -> zenoh.Queryable:
        """Declare the queryable on ``oran/v1/xapp/action``."""
        return session.declare_queryable(keys.xapp_action(), self.on_query)

    def on_query(self, query: zenoh.Query) -> None:
        """Decode the request and queue it (never blocks Zenoh's thread)."""
        received_ns = time.perf_counter_ns()
        try:
            request = decode(ActionRequest, query.payload, query.encoding)
        except WireError as exc:
            with query:
                _refuse(query, Error.CODE_INVALID_ARGUMENT, str(exc))
            return
        model_id = request.model_id if request.HasField("model_id") else None
        try:
            observation = observation_of(request)
        except InvalidRequest as exc:
            with query:
                _refuse(query, exc.code, str(exc))
            return
        decision = self._actions.submit(
            request.scenario, model_id, observation, request.map_version
        )
        decision.add_done_callback(partial(_answer, query, received_ns))


def observation_of(request: ActionRequest) -> np.ndarray | MapState:
    """What a request gives its model to read: the UAV's state (a planning model) or the
    observation vector (a flat one); InvalidRequest for both, or for a state no UAV can be in."""
    if request.HasField("state"):
        if request.observation:
            raise InvalidRequest("a request carries an observation vector or a state, not both")
        return MapState.of(request.state)
    return np.array(request.observation, np.float32)


def _answer(query: zenoh.Query, received_ns: int, decision: Future[Decision]) -> None:
    """Reply with the decision, or with the Error of its failure; finalise the query."""
    with query:
        try:
            result = decision.result()
        except ActionError as exc:
            _refuse(query, exc.code, str(exc))
            return
        except Exception:
            log.exception("%s failed", query.key_expr)
            _refuse(query, Error.CODE_INTERNAL, "internal error (see the xApp's log)")
            return
        latency_us = (time.perf_counter_ns() - received_ns) // 1000
        reply(
            query,
            ActionReply(
                action=result.action,
                model_id=result.model_id,
                q_values=result.q_values.tolist(),
                latency_us=latency_us,
            ),
        )


def _refuse(query: zenoh.Query, code: Error.Code, reason: str) -> None:
    level = logging.INFO if code == Error.CODE_NOT_FOUND else logging.WARNING
    log.log(level, "%s refused: %s", query.key_expr, reason)
    reply_error(query, code, reason)
