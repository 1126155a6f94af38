"""Fixtures of the SDL tests (the same tests on every backend of the ``database_url`` fixture):
the migrated store, a Zenoh router on loopback, a started Shared Data Layer and a client
session that reaches it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import zenoh
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.core.db import make_engine, session_factory
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.migrate import upgrade
from tests.support.databases import reachable
from tests.support.loopback import client_settings, wait_until, zenoh_router
from uavoran.wire.session import open_session


@pytest.fixture
def store(database_url: str) -> Iterator[sessionmaker[Session]]:
    """Sessions on the migrated test database."""
    engine = make_engine(database_url)
    upgrade(engine)
    yield session_factory(engine)
    engine.dispose()


@pytest.fixture(scope="module")
def router_endpoint() -> Iterator[str]:
    """Endpoint of a Zenoh router on loopback."""
    with zenoh_router() as (_session, endpoint):
        yield endpoint


@pytest.fixture
def sdl_settings(database_url: str, router_endpoint: str, tmp_path) -> SdlSettings:
    """SDL settings: client of the test router, the test database, a free REST port."""
    return client_settings(
        router_endpoint,
        SdlSettings,
        database_url=database_url,
        data_dir=tmp_path,
        sdl_port=0,
        upload_max_bytes=2 * 2**20,
        telemetry_flush_interval_s=0.05,
    )


@pytest.fixture
def sdl(sdl_settings: SdlSettings) -> Iterator[SharedDataLayer]:
    """A started SDL without REST."""
    service = SharedDataLayer(sdl_settings, rest=False).start()
    yield service
    service.stop()


@pytest.fixture
def client(sdl: SharedDataLayer, router_endpoint: str) -> Iterator[zenoh.Session]:
    """A client session that the SDL's queryables already answer."""
    session = open_session(client_settings(router_endpoint))
    assert wait_until(lambda: reachable(session)), "the SDL's queryables never became reachable"
    yield session
    session.close()
