"""``GET /health``: the service is up and its database answers."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from services.shared_data_layer.api.deps import SessionDep
from services.shared_data_layer.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health")
def health(session: SessionDep) -> Health:
    """``ok``, the database dialect and the schema revision it is at."""
    revision = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    return Health(status="ok", database=session.bind.dialect.name, schema_revision=revision)
