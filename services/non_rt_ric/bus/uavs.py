"""The UAVs as the dashboard sees them: which are up (their liveliness tokens), and what they
publish, telemetry, mission status and results, bridged from Zenoh to any number of
listeners (the browsers of ``GET /v1/telemetry/stream``).

Each sample is decoded and encoded once, as a server-sent event, then offered to every
listener. A listener has a bounded queue on its own asyncio loop: one that falls behind loses
its oldest events (counted), never holding the others back. Samples that do not decode, or
whose ``uav_id`` is not their key's, are logged and dropped.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import zenoh
from google.protobuf.message import Message

from services.catch_up import CatchUp
from services.non_rt_ric.bus.missions import decoding
from uavoran.jsonio import strict_json
from uavoran.wire import keys
from uavoran.wire.codec import to_dict
from uavoran.wire.messages import MissionResult, MissionStatus, Telemetry

log = logging.getLogger(__name__)

QUEUE_SIZE = 1024
"""Events a listener may lag behind before its oldest are dropped."""
KEEPALIVE_S = 15.0
"""Longest silence on a stream before a comment line keeps it open (and finds out whether
the browser is still there) [s]."""


class FeedClosed(RuntimeError):
    """The feed is closed: the rApp is stopping."""


@dataclass(frozen=True)
class Event:
    """One sample as a server-sent event: its kind (``telemetry``, ``status``, ``result``)
    and the message as JSON (protobuf's JSON mapping, field names as in the .proto)."""

    kind: str
    data: str

    def frame(self) -> str:
        """The ``event:`` / ``data:`` lines of the event stream."""
        return f"event: {self.kind}\ndata: {self.data}\n\n"


class Listener:
    """One listener's bounded queue, fed from any thread, read on its asyncio loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop, size: int) -> None:
        self._loop = loop
        self._queue: asyncio.Queue[Event | None] = asyncio.Queue(size)
        self.dropped = 0
        """Events lost because this listener fell behind."""

    def offer(self, event: Event | None) -> None:
        """Queue ``event`` (None: the end), from any thread."""
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody reads this listener
            self._loop.call_soon_threadsafe(self._put, event)

    def _put(self, event: Event | None) -> None:
        if self._queue.full():
            self._queue.get_nowait()
            self.dropped += 1
        self._queue.put_nowait(event)

    async def frames(self, keepalive_s: float = KEEPALIVE_S) -> AsyncIterator[str]:
        """The event stream's frames until the feed closes; a comment after ``keepalive_s``
        [s] of silence."""
        while True:
            try:
                event = await asyncio.wait_for(self._queue.get(), keepalive_s)
            except TimeoutError:
                yield ": keepalive\n\n"
                continue
            if event is None:
                return
            yield event.frame()


class UavFeed:
    """The UAVs that are up, and their samples for any number of listeners.

    Args:
        session: an open Zenoh session.
        queue_size: events each listener may lag behind.
    """

    def __init__(
        self,
        session: zenoh.Session,
        *,
        queue_size: int = QUEUE_SIZE,
        on_caught_up: Callable[[str, Telemetry], None] | None = None,
    ) -> None:
        self._session = session
        self._queue_size = queue_size
        self._on_caught_up = on_caught_up
        self._catch_up: CatchUp | None = None
        self._listeners: set[Listener] = set()
        self._lock = threading.Lock()
        self._closed = False

    def declare(self) -> list[zenoh.Subscriber]:
        """Subscribe to every UAV's telemetry, mission status and mission result; telemetry
        missed while the link was down is caught up from the SDL (:mod:`services.catch_up`)
        and relayed, and told to ``on_caught_up``."""
        self._catch_up = CatchUp(self._session, self._caught_up)
        routes: list[tuple[str, str, type[Message]]] = [
            (keys.uav_telemetry(keys.ANY), "telemetry", Telemetry),
            (keys.uav_mission_status(keys.ANY), "status", MissionStatus),
            (keys.uav_mission_result(keys.ANY), "result", MissionResult),
        ]
        return [
            self._session.declare_subscriber(key, decoding(message_type, self._relay(kind)))
            for key, kind, message_type in routes
        ]

    def alive(self, timeout_s: float = 1.0) -> list[str]:
        """Ids of the UAV agents whose liveliness token is up, sorted."""
        replies = self._session.liveliness().get(keys.uav_alive(keys.ANY), timeout=timeout_s)
        return sorted({keys.uav_id_of(str(r.ok.key_expr)) for r in replies if r.ok is not None})

    @contextmanager
    def listen(self) -> Iterator[Listener]:
        """A listener on the running asyncio loop, fed until the block ends or the feed
        closes; :class:`FeedClosed` once it is closed."""
        listener = Listener(asyncio.get_running_loop(), self._queue_size)
        with self._lock:
            if self._closed:
                raise FeedClosed("the rApp is stopping")
            self._listeners.add(listener)
        try:
            yield listener
        finally:
            with self._lock:
                self._listeners.discard(listener)
            if listener.dropped:
                log.info("a telemetry listener fell behind: %d events dropped", listener.dropped)

    @property
    def closed(self) -> bool:
        """Whether the feed is closed (it takes no new listener)."""
        with self._lock:
            return self._closed

    @property
    def listeners(self) -> int:
        """How many listeners there are."""
        with self._lock:
            return len(self._listeners)

    def close(self) -> None:
        """End every listener's stream and take no new one; stop catching up."""
        with self._lock:
            self._closed = True
            listeners = list(self._listeners)
        for listener in listeners:
            listener.offer(None)
        if self._catch_up is not None:
            self._catch_up.close()

    def _caught_up(self, sample: Telemetry) -> None:
        self._relay("telemetry")(sample.uav_id, sample)
        if self._on_caught_up is not None:
            self._on_caught_up(sample.uav_id, sample)

    def _relay(self, kind: str) -> Callable[[str, Message], None]:
        def relay(uav_id: str, message: Message) -> None:
            if message.uav_id != uav_id:
                log.warning("%s of UAV %r on the key of %r dropped", kind, message.uav_id, uav_id)
                return
            event = Event(kind, strict_json(to_dict(message), sort_keys=False))
            with self._lock:
                listeners = list(self._listeners)
            for listener in listeners:
                listener.offer(event)
            if kind == "telemetry" and self._catch_up is not None:
                self._catch_up.seen(message)  # type: ignore[arg-type]

        return relay
