"""The UAV's retries of calls to the SDL: no answer and an unavailable database are tried
again, a refusal is not, and a download gives up after its time."""

from __future__ import annotations

import threading

import pytest

from services.uav_oru.acked import Stopped, retried
from uavoran.wire.errors import RemoteError, ReplyTimeout
from uavoran.wire.messages import Error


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
    assert retried(call, "upload", threading.Event(), backoff_s=(0.001, 0.002)) == 4


def test_a_refusal_is_not_tried_again() -> None:
    refused = RemoteError(Error.CODE_INVALID_ARGUMENT, "CODE_INVALID_ARGUMENT", "bad", "k")
    with pytest.raises(RemoteError, match="bad"):
        retried(failing(refused), "upload", threading.Event(), backoff_s=(0.001, 0.002))


def test_it_gives_up_after_its_time_or_when_stopped() -> None:
    never = failing(*[ReplyTimeout("no reply")] * 1000)
    with pytest.raises(ReplyTimeout):
        retried(never, "download", threading.Event(), backoff_s=(0.01, 0.01), give_up_s=0.05)
    stop = threading.Event()
    stop.set()
    with pytest.raises(Stopped, match="download"):
        retried(never, "download", stop)
