"""Trying again: one exponential back-off and one retry loop for every call that waits out a
peer (the SDL that does not answer yet, a database that is restarting).

:class:`Backoff` is the sequence of waits (doubling from a first wait up to a cap);
:func:`retried` calls a function until it returns, waiting that sequence out between tries
while the error is one worth trying again, until a deadline, a number of attempts, or a stop
event says enough.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TypeVar

log = logging.getLogger(__name__)
T = TypeVar("T")


class Stopped(Exception):
    """The caller is stopping: the work in hand is abandoned."""


class Backoff:
    """Waits that double from ``first_s`` up to ``max_s`` [s]; :meth:`reset` starts over."""

    def __init__(self, first_s: float = 0.2, max_s: float = 5.0) -> None:
        self.first_s, self.max_s = first_s, max_s
        self._next_s = first_s

    def next_s(self) -> float:
        """The wait before the next try [s] (and the one after it doubles)."""
        wait_s = self._next_s
        self._next_s = min(2 * wait_s, self.max_s)
        return wait_s

    def reset(self) -> None:
        """The next wait is ``first_s`` again (after a success)."""
        self._next_s = self.first_s


def retried(
    call: Callable[[], T],
    what: str,
    *,
    retry_on: Callable[[Exception], bool],
    backoff_s: tuple[float, float] = (0.2, 5.0),
    give_up_s: float | None = None,
    attempts: int | None = None,
    stop: threading.Event | None = None,
) -> T:
    """``call()`` until it returns, tried again after :class:`Backoff` waits from
    ``backoff_s[0]`` up to ``backoff_s[1]`` [s] while it raises an exception that ``retry_on``
    accepts; ``what`` names it in the log.

    Raises:
        Exception: the call's own, when ``retry_on`` refuses it, when the next wait would end
            past ``give_up_s`` [s] from the start, or after ``attempts`` tries (None: no limit).
        Stopped: ``stop`` was set before the call succeeded.
    """
    deadline = None if give_up_s is None else time.monotonic() + give_up_s
    backoff, attempt = Backoff(*backoff_s), 1
    stop = stop or threading.Event()
    while not stop.is_set():
        try:
            return call()
        except Exception as exc:
            wait_s = backoff.next_s()
            late = deadline is not None and time.monotonic() + wait_s > deadline
            if not retry_on(exc) or late or (attempts is not None and attempt >= attempts):
                raise
            log.warning(
                "%s failed (attempt %d: %s); retrying in %.1f s", what, attempt, exc, wait_s
            )
        stop.wait(wait_s)
        attempt += 1
    raise Stopped(f"stopped before the {what} succeeded")
