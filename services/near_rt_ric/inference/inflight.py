"""One piece of background work per key: a caller asking for a key already in flight gets the
same future (one model download, one map load, one plan however many requests wait)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from concurrent.futures import Executor, Future
from typing import Any

from services.near_rt_ric.inference.errors import Stopping


class InFlight:
    """Work on ``executor``, at most one run per key at a time."""

    def __init__(self, executor: Executor) -> None:
        self._executor = executor
        self._lock = threading.Lock()
        self._futures: dict[Hashable, Future] = {}

    def submit(self, key: Hashable, work: Callable[[], Any]) -> Future:
        """The future of ``work()`` for ``key``: the one in flight, or a new one.

        Raises:
            Stopping: the executor is shut down.
        """
        with self._lock:
            future = self._futures.get(key)
            if future is None:
                try:
                    future = self._executor.submit(self._run, key, work)
                except RuntimeError:
                    raise Stopping("the xApp is stopping") from None
                self._futures[key] = future
            return future

    def _run(self, key: Hashable, work: Callable[[], Any]) -> Any:
        try:
            return work()
        finally:
            with self._lock:  # taken after submit() stored the future
                del self._futures[key]
