"""Alembic environment: runs on the connection :func:`..migrate.upgrade` hands over, or on
``sqlalchemy.url`` (authoring revisions)."""

from alembic import context
from sqlalchemy import create_engine

from services.shared_data_layer.storage.tables import Base


def _run(connection: object) -> None:
    context.configure(
        connection=connection,
        target_metadata=Base.metadata,
        render_as_batch=True,
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


connection = context.config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:
    engine = create_engine(context.config.get_main_option("sqlalchemy.url"))
    with engine.begin() as own_connection:
        _run(own_connection)
    engine.dispose()
