"""Retries of calls to the SDL (the one retry loop, with the UAV's rule): no answer and an
unavailable database are tried again, a refusal is not, a download gives up after its time,
an upload after its attempts."""

from __future__ import annotations

import threading

import pytest

from services.uav_oru.acked import sdl_busy
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import Error
from uavoran.wire.retry import Backoff, Stopped, retried


def failing(*errors: Exception):
    """A call raising ``errors`` in turn, then returning how many calls it took."""
    calls = []

    def call() -> int:
        calls.append(1)
        if len(calls) <= len(errors):
            raise errors[len(calls) - 1]
        return len(calls)

    return call


def unavailable() -> RemoteError:
    return RemoteError(Error.CODE_UNAVAILABLE, "CODE_UNAVAILABLE", "database unavailable", "k")


def test_no_answer_and_an_unavailable_database_are_tried_again() -> None:
    call = failing(ReplyTimeout("no reply"), unavailable(), ReplyTimeout("no reply"))
    assert retried(call, "upload", retry_on=sdl_busy, backoff_s=(0.001, 0.002)) == 4


def test_a_refusal_is_not_tried_again() -> None:
    refused = RemoteError(Error.CODE_INVALID_ARGUMENT, "CODE_INVALID_ARGUMENT", "bad", "k")
    with pytest.raises(RemoteError, match="bad"):
        retried(failing(refused), "upload", retry_on=sdl_busy, backoff_s=(0.001, 0.002))


def test_it_gives_up_after_its_time_or_when_stopped() -> None:
    never = failing(*[ReplyTimeout("no reply")] * 1000)
    with pytest.raises(ReplyTimeout):
        retried(never, "download", retry_on=sdl_busy, backoff_s=(0.01, 0.01), give_up_s=0.05)
    stop = threading.Event()
    stop.set()
    with pytest.raises(Stopped, match="download"):
        retried(never, "download", retry_on=sdl_busy, stop=stop)


def test_attempts_bound_the_tries_and_the_waits_double_to_their_cap() -> None:
    timeouts = failing(*[ReplyTimeout("no reply")] * 5)
    with pytest.raises(ReplyTimeout):
        retried(timeouts, "upload", retry_on=sdl_busy, backoff_s=(0.0, 0.0), attempts=3)
    assert retried(timeouts, "upload", retry_on=sdl_busy, backoff_s=(0.0, 0.0), attempts=3) == 6
    backoff = Backoff(0.2, 1.0)
    assert [backoff.next_s() for _ in range(5)] == [0.2, 0.4, 0.8, 1.0, 1.0]
    backoff.reset()
    assert backoff.next_s() == 0.2
