"""Client side of the queryables: one request, one decoded reply (or a clear error)."""

from __future__ import annotations

import logging
from typing import Any, TypeVar

import zenoh
from google.protobuf.message import Message

from uavoran.wire import keys
from uavoran.wire.codec import decode, encode, remote_error
from uavoran.wire.errors import RemoteError, ReplyTimeout, WireError
from uavoran.wire.messages import Error, ModelArtifact, UploadAck
from uavoran.wire.retry import retried

log = logging.getLogger(__name__)

ZENOH_TIMEOUT = "Timeout"
"""The payload of the error reply Zenoh itself sends when a query times out at a queryable
that had not answered."""
M = TypeVar("M", bound=Message)


def request(
    session: zenoh.Session,
    selector: str,
    reply_type: type[M],
    message: Message | None = None,
    *,
    timeout_s: float = 10.0,
) -> M:
    """Query ``selector`` (with ``message`` as payload, if any); the first reply, decoded.

    Raises:
        RemoteError: the queryable answered with an ``Error``.
        ReplyTimeout: nothing answered within ``timeout_s`` [s].
        WireError: the reply is not a ``reply_type``.
    """
    options: dict[str, Any] = {"timeout": timeout_s}
    if message is not None:
        options["payload"], options["encoding"] = encode(message)
    for answer in session.get(selector, **options):
        return _decoded(answer, reply_type)
    raise ReplyTimeout(f"no reply to {selector} within {timeout_s:g} s")


def request_all(
    session: zenoh.Session,
    selector: str,
    reply_type: type[M],
    *,
    timeout_s: float = 10.0,
) -> list[M]:
    """Query ``selector`` and collect every reply until the queryables are done (or
    ``timeout_s`` [s] passes), decoded; RemoteError if one answered with an ``Error``."""
    replies = []
    for answer in session.get(selector, timeout=timeout_s):
        replies.append(_decoded(answer, reply_type))
    return replies


def _decoded(answer: zenoh.Reply, reply_type: type[M]) -> M:
    """A reply's message, decoded; its :class:`RemoteError` raised if it is an error."""
    if answer.ok is not None:
        return decode(reply_type, answer.ok.payload, answer.ok.encoding)
    err = answer.err
    assert err is not None  # a reply is a sample or an error
    error = remote_error(err.payload, err.encoding)
    if error.code == Error.CODE_UNSPECIFIED and error.reason == ZENOH_TIMEOUT:
        # Zenoh's own error reply: a queryable took the query but did not answer in time
        raise ReplyTimeout("a queryable took the query but did not answer in time (busy)")
    raise error


def answers(
    session: zenoh.Session,
    selector: str,
    reply_type: type[Message],
    message: Message | None = None,
    *,
    timeout_s: float = 0.5,
) -> bool:
    """Whether a queryable of ``selector`` answers within ``timeout_s`` [s]; an Error reply
    counts (it answered), silence or a broken reply does not."""
    try:
        request(session, selector, reply_type, message, timeout_s=timeout_s)
    except RemoteError:
        return True
    except WireError:  # ReplyTimeout included
        return False
    return True


def sdl_answers(session: zenoh.Session, timeout_s: float = 0.5) -> bool:
    """Whether the Shared Data Layer answers: a metadata-only latest-model query gets a
    reply ("no model stored" counts) within ``timeout_s`` [s]."""
    return answers(
        session, keys.sdl_model_latest(weights=False), ModelArtifact, timeout_s=timeout_s
    )


def upload(
    session: zenoh.Session,
    kind: keys.UploadKind,
    message: Message,
    *,
    timeout_s: float = 10.0,
    attempts: int = 3,
) -> UploadAck:
    """Upload ``message`` to the Shared Data Layer and wait for its acknowledgement.

    Uploads are idempotent, so a timed-out attempt is retried (``attempts`` in all); an
    error reply is not retried.

    Raises:
        RemoteError: the SDL refused the upload (its ``Error`` says why).
        ReplyTimeout: no acknowledgement after ``attempts`` tries of ``timeout_s`` [s] each.
    """
    key = keys.sdl_upload(kind)
    return retried(
        lambda: request(session, key, UploadAck, message, timeout_s=timeout_s),
        f"upload to {key}",
        retry_on=lambda exc: isinstance(exc, ReplyTimeout),
        backoff_s=(0.0, 0.0),
        attempts=attempts,
    )
