"""Shared test setup: a private radio-map cache per test session and a data directory per
test (no test may touch the user's ``~/.local/share/uavoran``, and no test sees another's
files: a UAV agent's outbox, the rApp's journal), and the fixtures every tier uses."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("UAVORAN_CACHE_DIR", tempfile.mkdtemp(prefix="uavoran-test-cache-"))
os.environ.setdefault("UAVORAN_DATA_DIR", tempfile.mkdtemp(prefix="uavoran-test-data-"))

from tests.support.databases import BACKENDS, fresh_database


@pytest.fixture(autouse=True)
def _data_dir_of_its_own(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """UAVORAN_DATA_DIR in the test's own temporary directory (made when first used)."""
    monkeypatch.setenv("UAVORAN_DATA_DIR", str(tmp_path / "uavoran-data"))


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A database of its own on each backend: SQLite, and PostgreSQL when
    UAVORAN_TEST_POSTGRES_URL is set (:func:`tests.support.databases.fresh_database`)."""
    with fresh_database(request.param, tmp_path) as url:
        yield url
