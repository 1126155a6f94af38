"""The xApp in the tests: started in-process, asked over Zenoh, fed models through the SDL."""

from __future__ import annotations

from typing import Any

import numpy as np
import zenoh

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from tests.support.loopback import client_settings
from uavoran.model.checkpoint import SavedModel
from uavoran.model.wire import model_artifact
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import ActionReply, ActionRequest
from uavoran.wire.query import request, upload


def xapp_answers(session: zenoh.Session) -> bool:
    """Whether the xApp's queryable answers (an Error reply counts)."""
    try:
        request(session, keys.xapp_action(), ActionReply, ActionRequest(), timeout_s=0.2)
    except RemoteError:
        return True
    except ReplyTimeout:
        return False
    return True


def start_xapp(router_endpoint: str, *, max_batch: int = 256, **keywords: Any) -> NearRtRic:
    """A started xApp, client of the router, REST on a free port (``keywords``: those of
    :class:`NearRtRic`)."""
    settings = client_settings(router_endpoint, XappSettings, xapp_port=0, xapp_max_batch=max_batch)
    return NearRtRic(settings, **keywords).start()


def publish(session: zenoh.Session, model: SavedModel, created_unix_ms: int | None = None) -> str:
    """Upload ``model`` to the SDL (acknowledged); its id."""
    return upload(session, keys.UploadKind.MODELS, model_artifact(model, created_unix_ms)).id


def ask(
    session: zenoh.Session,
    observation: np.ndarray,
    scenario: str = "base",
    model_id: str | None = None,
    uav_id: str = "uav-1",
) -> ActionReply:
    """The xApp's reply to one ActionRequest over Zenoh."""
    message = ActionRequest(
        uav_id=uav_id, scenario=scenario, observation=observation.tolist(), deadline_ms=50
    )
    if model_id is not None:
        message.model_id = model_id
    return request(session, keys.xapp_action(), ActionReply, message, timeout_s=10.0)
