"""Fixtures of the xApp tests: a Zenoh router on loopback, a real Shared Data Layer (SQLite in
``tmp_path``, no REST), the xApp in-process (REST on a free port) and a client session that
both answer; helpers to upload a model and to ask for an action."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.settings import XappSettings
from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from tests.integration.sdl.conftest import reachable
from tests.unit.wire.loopback import client_settings, wait_until, zenoh_router
from uavoran.model.checkpoint import SavedModel
from uavoran.model.wire import model_artifact
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import ActionReply, ActionRequest
from uavoran.wire.query import request, upload
from uavoran.wire.session import open_session


@pytest.fixture(scope="module")
def router_endpoint() -> Iterator[str]:
    """Endpoint of a Zenoh router on loopback."""
    with zenoh_router() as (_session, endpoint):
        yield endpoint


@pytest.fixture
def sdl(router_endpoint: str, tmp_path: Path) -> Iterator[SharedDataLayer]:
    """A started SDL on a SQLite file of its own, without REST."""
    settings = client_settings(
        router_endpoint,
        SdlSettings,
        database_url=f"sqlite:///{tmp_path / 'sdl.sqlite3'}",
        data_dir=tmp_path,
    )
    with SharedDataLayer(settings, rest=False) as service:
        yield service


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


@pytest.fixture
def xapp(sdl: SharedDataLayer, router_endpoint: str) -> Iterator[NearRtRic]:
    """A started xApp with REST (``xapp.rest_port``) in front of the SDL."""
    service = start_xapp(router_endpoint, fetch_timeout_s=5.0)
    yield service
    service.stop()


@pytest.fixture
def client(xapp: NearRtRic, router_endpoint: str) -> Iterator[zenoh.Session]:
    """A client session that the SDL's and the xApp's queryables already answer."""
    with open_session(client_settings(router_endpoint)) as session:
        assert wait_until(lambda: reachable(session)), "the SDL never became reachable"
        assert wait_until(lambda: xapp_answers(session)), "the xApp never became reachable"
        yield session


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
