"""Calls to the Shared Data Layer that are tried again until it answers: uploads until it
acknowledges them, downloads for a while."""

from __future__ import annotations

import logging
import threading

import zenoh
from google.protobuf.message import Message

from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import Error, UploadAck
from uavoran.wire.query import upload
from uavoran.wire.retry import retried

log = logging.getLogger(__name__)


def sdl_busy(exc: Exception) -> bool:
    """Whether an SDL call's error is worth trying again: no answer (the SDL is restarting),
    or an answer that its database is unavailable; any other refusal is final."""
    if isinstance(exc, RemoteError):
        return exc.code == Error.CODE_UNAVAILABLE
    return isinstance(exc, ReplyTimeout)


def upload_until_acked(
    session: zenoh.Session,
    kind: keys.UploadKind,
    message: Message,
    stop: threading.Event,
    *,
    timeout_s: float = 5.0,
    backoff_s: tuple[float, float] = (0.2, 5.0),
) -> UploadAck:
    """Upload ``message`` until the SDL acknowledges it (:func:`~uavoran.wire.retry.retried`
    while :func:`sdl_busy`). Uploads are
    idempotent, so a retry of one that was stored but not acknowledged is acked as a
    duplicate.

    Raises:
        RemoteError: the SDL refused the upload (retrying would not change its answer).
        Stopped: ``stop`` was set before an acknowledgement came.
    """
    return retried(
        lambda: upload(session, kind, message, timeout_s=timeout_s, attempts=1),
        f"{kind.value} upload",
        retry_on=sdl_busy,
        backoff_s=backoff_s,
        stop=stop,
    )
