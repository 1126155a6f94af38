"""Alembic migrations, run programmatically (no ``alembic.ini``): the SDL upgrades its
database to the newest revision when it starts.

A new revision, after a change to :mod:`.tables` (from the repository root)::

    python -c "from alembic import command; \\
      from services.shared_data_layer.storage.migrate import alembic_config; \\
      command.revision(alembic_config('sqlite:///rev.sqlite3'), 'what changed', autogenerate=True)"

(the database must be at the current head first: ``upgrade(make_engine(url))``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, Engine

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"

log = logging.getLogger(__name__)


def alembic_config(url: str | None = None, connection: Connection | None = None) -> Config:
    """Alembic's configuration for this package's migrations, on ``connection`` or ``url``."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    if url is not None:
        config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    config.attributes["connection"] = connection
    return config


def head_revision() -> str:
    """The newest revision of the migration scripts."""
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    assert head is not None, "no migration scripts"
    return head


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at; None for an empty database."""
    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def upgrade(engine: Engine) -> str:
    """Bring the database to the newest revision; returns it."""
    with engine.begin() as connection:
        before = MigrationContext.configure(connection).get_current_revision()
        command.upgrade(alembic_config(connection=connection), "head")
    head = head_revision()
    if before != head:
        log.info("database %s migrated from %s to %s", engine.url.render_as_string(), before, head)
    return head
