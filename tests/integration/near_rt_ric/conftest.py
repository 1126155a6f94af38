"""Fixtures of the xApp tests: a Zenoh router on loopback, a real Shared Data Layer (SQLite in
``tmp_path``, no REST), the xApp in-process (REST on a free port) and a client session that
both answer; helpers to upload a model and to ask for an action."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from services.near_rt_ric.app import NearRtRic
from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from tests.support.databases import reachable
from tests.support.loopback import client_settings, wait_until, zenoh_router
from tests.support.xapp import start_xapp, xapp_answers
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
