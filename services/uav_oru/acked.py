"""Uploads that are retried until the Shared Data Layer acknowledges them."""

from __future__ import annotations

import logging
import threading

import zenoh
from google.protobuf.message import Message

from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import Error, UploadAck
from uavoran.wire.query import upload

log = logging.getLogger(__name__)


class Stopped(Exception):
    """The agent is stopping: the work in hand is abandoned."""


def upload_until_acked(
    session: zenoh.Session,
    kind: keys.UploadKind,
    message: Message,
    stop: threading.Event,
    *,
    timeout_s: float = 5.0,
    backoff_s: tuple[float, float] = (0.2, 5.0),
) -> UploadAck:
    """Upload ``message`` and retry, with exponential back-off from ``backoff_s[0]`` up to
    ``backoff_s[1]`` [s], until the SDL acknowledges it (no answer, or an SDL whose database
    is unavailable, is tried again). Uploads are idempotent, so a retry
    of one that was stored but not acknowledged is acked as a duplicate.

    Raises:
        RemoteError: the SDL refused the upload (retrying would not change its answer).
        Stopped: ``stop`` was set before an acknowledgement came.
    """
    wait_s, attempt = backoff_s[0], 1
    while not stop.is_set():
        try:
            return upload(session, kind, message, timeout_s=timeout_s, attempts=1)
        except (ReplyTimeout, RemoteError) as exc:
            if isinstance(exc, RemoteError) and exc.code != Error.CODE_UNAVAILABLE:
                raise
            log.warning(
                "%s upload not acknowledged (attempt %d: %s); retrying in %.1f s",
                kind.value,
                attempt,
                exc,
                wait_s,
            )
        stop.wait(wait_s)
        wait_s, attempt = min(2 * wait_s, backoff_s[1]), attempt + 1
    raise Stopped(f"stopped before the {kind.value} upload was acknowledged")
