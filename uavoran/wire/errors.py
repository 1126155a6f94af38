"""Errors of the wire layer: broken payloads or keys, error replies, missing replies."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uavoran.wire.messages import Error


class WireError(Exception):
    """A payload, encoding or key expression that breaks the wire contract."""


class RemoteError(WireError):
    """The queried service answered with an ``uavoran.v1.Error`` reply.

    Attributes:
        code: the ``Error.Code`` value (e.g. ``Error.CODE_NOT_FOUND``).
        code_name: its name (e.g. ``"CODE_NOT_FOUND"``).
        reason: the human-readable message of the reply.
        key_expr: the key expression of the failed query.
    """

    def __init__(self, code: Error.Code, code_name: str, reason: str, key_expr: str) -> None:
        super().__init__(f"{key_expr}: {code_name}: {reason}")
        self.code = code
        self.code_name = code_name
        self.reason = reason
        self.key_expr = key_expr


class ReplyTimeout(WireError):
    """No queryable answered a query before its timeout."""
