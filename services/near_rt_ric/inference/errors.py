"""Why an action request was not answered; each error names its ``uavoran.v1.Error`` code
(the Zenoh reply) and the REST layer maps each to an HTTP status."""

from __future__ import annotations

from typing import ClassVar

from uavoran.wire.messages import Error


class ActionError(Exception):
    """A request the xApp cannot answer; ``str(error)`` is the reason given to the caller."""

    code: ClassVar[Error.Code] = Error.CODE_INTERNAL
    """The ``Error.Code`` of the Zenoh error reply."""


class InvalidRequest(ActionError):
    """A malformed request: an invalid scenario or model id, an observation of the wrong
    length for the model."""

    code = Error.CODE_INVALID_ARGUMENT


class NoModel(ActionError):
    """No model is stored for the scenario, or the named model is not stored."""

    code = Error.CODE_NOT_FOUND


class SdlUnavailable(ActionError):
    """The Shared Data Layer did not answer (or failed) when a model had to be fetched."""


class BadModel(ActionError):
    """The SDL answered with a model the xApp cannot use (altered weights, another format,
    weights that do not fit their own config)."""


class Stopping(ActionError):
    """The xApp is stopping and takes no more requests."""
