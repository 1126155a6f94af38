"""Fixtures of the SDL tests: the same tests on SQLite and, when UAVORAN_TEST_POSTGRES_URL is
set, on PostgreSQL (a fresh schema per test; an unreachable server fails the tests); a Zenoh
router on loopback; a started Shared Data Layer and a client session that reaches it."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import zenoh
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.core.db import make_engine, session_factory
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.migrate import upgrade
from tests.unit.wire.loopback import client_settings, wait_until, zenoh_router
from uavoran.wire.query import sdl_answers
from uavoran.wire.session import open_session

POSTGRES_ENV = "UAVORAN_TEST_POSTGRES_URL"
BACKENDS = ["sqlite", *(["postgresql"] if os.environ.get(POSTGRES_ENV) else [])]


@contextmanager
def fresh_database(backend: str, tmp_path: Path) -> Iterator[str]:
    """The URL of a database of its own: a SQLite file in ``tmp_path``, or a fresh
    PostgreSQL schema (at UAVORAN_TEST_POSTGRES_URL) dropped after."""
    if backend == "sqlite":
        yield f"sqlite:///{tmp_path / 'sdl.sqlite3'}"
        return
    base = make_url(os.environ[POSTGRES_ENV])
    schema = f"sdl_test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(base)
    with admin.begin() as connection:  # fails, not skips, when the server is unreachable
        connection.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        url = base.update_query_dict({"options": f"-csearch_path={schema}"})
        yield url.render_as_string(hide_password=False)
    finally:
        with admin.begin() as connection:
            connection.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A database of its own on each backend (:func:`fresh_database`)."""
    with fresh_database(request.param, tmp_path) as url:
        yield url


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


def reachable(session: zenoh.Session) -> bool:
    """Whether the SDL's model queryable answers (an Error reply counts)."""
    return sdl_answers(session, timeout_s=0.2)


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
