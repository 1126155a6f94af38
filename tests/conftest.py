"""Shared test setup: a private radio-map cache and data directory per test session (no test
may touch the user's ``~/.local/share/uavoran``; a test that needs a data directory of its own
names one), and the fixtures every tier uses."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("UAVORAN_CACHE_DIR", tempfile.mkdtemp(prefix="uavoran-test-cache-"))
os.environ.setdefault("UAVORAN_DATA_DIR", tempfile.mkdtemp(prefix="uavoran-test-data-"))

from tests.support.databases import BACKENDS, fresh_database


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A database of its own on each backend: SQLite, and PostgreSQL when
    UAVORAN_TEST_POSTGRES_URL is set (:func:`tests.support.databases.fresh_database`)."""
    with fresh_database(request.param, tmp_path) as url:
        yield url
