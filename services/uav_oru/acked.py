"""Calls to the Shared Data Layer that are tried again until it answers: uploads until it
acknowledges them, downloads for a while."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import zenoh
from google.protobuf.message import Message

from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import Error, UploadAck
from uavoran.wire.query import upload

log = logging.getLogger(__name__)
T = TypeVar("T")


class Stopped(Exception):
    """The agent is stopping: the work in hand is abandoned."""


def retried(
    call: Callable[[], T],
    what: str,
    stop: threading.Event,
    *,
    backoff_s: tuple[float, float] = (0.2, 5.0),
    give_up_s: float | None = None,
) -> T:
    """``call()`` until it returns, tried again with exponential back-off from
    ``backoff_s[0]`` up to ``backoff_s[1]`` [s] when the SDL does not answer or answers that
    its database is unavailable; ``what`` names it in the log.

    Raises:
        RemoteError: the SDL refused (trying again would not change its answer).
        ReplyTimeout: no answer for ``give_up_s`` [s] (None: never give up).
        Stopped: ``stop`` was set first.
    """
    deadline = None if give_up_s is None else time.monotonic() + give_up_s
    wait_s, attempt = backoff_s[0], 1
    while not stop.is_set():
        try:
            return call()
        except (ReplyTimeout, RemoteError) as exc:
            if isinstance(exc, RemoteError) and exc.code != Error.CODE_UNAVAILABLE:
                raise
            if deadline is not None and time.monotonic() + wait_s > deadline:
                raise
            log.warning(
                "%s failed (attempt %d: %s); retrying in %.1f s", what, attempt, exc, wait_s
            )
        stop.wait(wait_s)
        wait_s, attempt = min(2 * wait_s, backoff_s[1]), attempt + 1
    raise Stopped(f"stopped before the {what} succeeded")


def upload_until_acked(
    session: zenoh.Session,
    kind: keys.UploadKind,
    message: Message,
    stop: threading.Event,
    *,
    timeout_s: float = 5.0,
    backoff_s: tuple[float, float] = (0.2, 5.0),
) -> UploadAck:
    """Upload ``message`` until the SDL acknowledges it (:func:`retried`). Uploads are
    idempotent, so a retry of one that was stored but not acknowledged is acked as a
    duplicate.

    Raises:
        RemoteError: the SDL refused the upload (retrying would not change its answer).
        Stopped: ``stop`` was set before an acknowledgement came.
    """
    return retried(
        lambda: upload(session, kind, message, timeout_s=timeout_s, attempts=1),
        f"{kind.value} upload",
        stop,
        backoff_s=backoff_s,
    )
