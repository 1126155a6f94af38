"""``POST /v1/action``: the greedy action for an observation, through the same batcher as
the Zenoh queryable."""

from __future__ import annotations

import asyncio
import time

import numpy as np
from fastapi import APIRouter, HTTPException

from services.near_rt_ric.api.deps import ActionsDep
from services.near_rt_ric.api.schemas import ActionIn, ActionOut
from services.near_rt_ric.inference.errors import (
    ActionError,
    BadModel,
    InvalidRequest,
    NoModel,
    SdlUnavailable,
    Stopping,
)
from services.near_rt_ric.inference.maps import MapState

router = APIRouter(prefix="/v1", tags=["actions"])

STATUS: dict[type[ActionError], int] = {
    InvalidRequest: 422,
    NoModel: 404,
    BadModel: 502,
    SdlUnavailable: 503,
    Stopping: 503,
}
"""HTTP status of each reason a request is not answered (any other: 500)."""


@router.post(
    "/action",
    responses={
        404: {"description": "no model for the scenario, or the named model is unknown"},
        422: {
            "description": "an invalid body, an observation of the wrong length or of the "
            "other kind than the model reads, or a UAV off the map"
        },
        502: {"description": "the SDL holds a model the xApp cannot use"},
        503: {"description": "the Shared Data Layer did not answer, or the xApp is stopping"},
    },
)
async def post_action(body: ActionIn, actions: ActionsDep) -> ActionOut:
    """The greedy action of the latest model of ``scenario`` (or of ``model_id``)."""
    received_ns = time.perf_counter_ns()
    if body.state is not None:
        s = body.state
        observation: np.ndarray | MapState = MapState(
            (s.position.x_m, s.position.y_m),
            (s.target.x_m, s.target.y_m),
            s.last_move,
            s.reach_tolerance_m,
        )
    else:
        observation = np.array(body.observation, np.float32)
    try:
        decision = await asyncio.wrap_future(
            actions.submit(body.scenario, body.model_id, observation)
        )
    except ActionError as exc:
        raise HTTPException(STATUS.get(type(exc), 500), str(exc)) from None
    return ActionOut(
        action=decision.action,
        model_id=decision.model_id,
        q_values=decision.q_values.tolist(),
        latency_us=(time.perf_counter_ns() - received_ns) // 1000,
    )
