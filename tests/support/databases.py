"""Databases of their own for the tests: a SQLite file, or, when UAVORAN_TEST_POSTGRES_URL is
set, a fresh PostgreSQL schema (an unreachable server fails the tests); and whether the SDL
answers."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import zenoh
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from uavoran.wire.query import sdl_answers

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


def reachable(session: zenoh.Session) -> bool:
    """Whether the SDL's model queryable answers (an Error reply counts)."""
    return sdl_answers(session, timeout_s=0.2)
