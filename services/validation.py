"""Request validation the services' REST APIs share."""

from __future__ import annotations

from pydantic import AfterValidator

from uavoran.wire import keys
from uavoran.wire.errors import WireError


def key_chunk(what: str = "id") -> AfterValidator:
    """A pydantic validator of a name that becomes a Zenoh key chunk or a stored id
    (:func:`uavoran.wire.keys.chunk`): what ``chunk`` refuses becomes a 422 with its reason."""

    def check(value: str) -> str:
        try:
            return keys.chunk(value, what)
        except WireError as exc:
            raise ValueError(str(exc)) from None

    return AfterValidator(check)
