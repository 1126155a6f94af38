"""Dependencies injected into the routes (``SessionDep``) and the types of their parameters:
ids as the store holds them (``Id``; anything else is 422 before a query is made: PostgreSQL
refuses a NUL character outright) and integers a SQL ``BIGINT`` can carry."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from pydantic import Field
from sqlalchemy.orm import Session

from services.shared_data_layer.storage.tables import ID_LENGTH
from services.validation import key_chunk

MAX_SQL_INT = 2**63 - 1
"""Largest integer a query parameter may be (a signed 64-bit SQL integer)."""


Id = Annotated[
    str,
    Field(
        min_length=1,
        max_length=ID_LENGTH,
        description="not starting with @, without / * $ ? #, spaces, controls",
    ),
    key_chunk(),
]
"""An id (model, run, mission, UAV, scenario): a Zenoh key chunk of at most 128 characters."""


def get_session(request: Request) -> Iterator[Session]:
    """A database session for one request, from the app's session factory."""
    with request.app.state.sessions() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]
