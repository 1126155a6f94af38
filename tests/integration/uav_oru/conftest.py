"""Fixtures of the UAV agent's tests: a router, the SDL on SQLite and a client session."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import zenoh

from services.shared_data_layer.app import SharedDataLayer
from tests.support.loopback import client_settings, sqlite_sdl_settings, zenoh_router
from uavoran.wire.session import open_session


@pytest.fixture
def system(tmp_path) -> Iterator[tuple[zenoh.Session, SharedDataLayer, str]]:
    """A router, the SDL on SQLite and a client session; yields (client, sdl, endpoint)."""
    with zenoh_router() as (_router, endpoint):
        settings = sqlite_sdl_settings(endpoint, tmp_path)
        with SharedDataLayer(settings, rest=False) as sdl:
            client = open_session(client_settings(endpoint))
            try:
                yield client, sdl, endpoint
            finally:
                client.close()
