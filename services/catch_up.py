"""Viewers that catch up: a live viewer of telemetry (``uavoran watch``, the demo, the
rApp's feed to the dashboard) subscribes plainly, so what is published while its link is down
never reaches it. :class:`CatchUp` follows the steps each mission has shown and asks the
Shared Data Layer (``oran/v1/sdl/telemetry/{uav_id}/{mission_id}``) for the ones it missed:

- a jump in a mission's steps (the link came back mid-flight) makes it ask for the steps in
  between, again every :data:`RETRY_S` while some are still not stored (the SDL may be
  fetching them from the UAV's cache, or the UAV delivers them from its outbox when its
  flight ends), for :data:`GIVE_UP_S` at most; what the SDL still lacks then is reported,
  never silently skipped;
- the link coming back (the session's router seen again, looked at every second) makes it
  ask for the steps after the last shown of every mission it follows (the flight may have
  ended while the link was down).

Caught-up samples are handed to ``emit`` in step order from the catch-up's own thread, marked
by the caller as it likes (``watch`` prints "from the SDL")."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from uavoran.wire import keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Telemetry, TelemetryBatch
from uavoran.wire.query import request

log = logging.getLogger(__name__)

RETRY_S = 2.0
"""How often [s] steps still missing are asked for again."""
GIVE_UP_S = 60.0
"""How long [s] steps are asked for before they are reported as not in the SDL."""
LINK_POLL_S = 1.0
"""How often [s] the session's link to its router is looked at."""
QUERY_TIMEOUT_S = 3.0
"""How long [s] one question to the SDL waits for its answer."""
MAX_FOLLOWED = 256
"""Missions followed at most (the oldest are forgotten)."""


@dataclass
class _Mission:
    last: int = -1
    """The highest step shown."""
    missing: set[int] = field(default_factory=set)
    """Steps below ``last`` not shown."""
    since: float = 0.0
    """When the oldest of ``missing`` was first noted (``time.monotonic()``)."""
    tail: bool = False
    """Ask for the steps after ``last`` (the link came back)."""


class CatchUp:
    """Fills the gaps of a live telemetry viewer from the SDL (see the module's docstring).

    Args:
        session: the viewer's Zenoh session.
        emit: called with each caught-up sample, in step order per mission.
        on_lost: called once with ``(uav_id, mission_id, steps)`` for steps the SDL did not
            have within :data:`GIVE_UP_S`.
    """

    def __init__(
        self,
        session: zenoh.Session,
        emit: Callable[[Telemetry], None],
        on_lost: Callable[[str, str, list[int]], None] | None = None,
        *,
        retry_s: float = RETRY_S,
        give_up_s: float = GIVE_UP_S,
    ) -> None:
        self._session, self._emit, self._on_lost = session, emit, on_lost
        self._retry_s, self._give_up_s = retry_s, give_up_s
        self._missions: dict[tuple[str, str], _Mission] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._linked = True
        self._thread = threading.Thread(target=self._run, name="catch-up", daemon=True)
        self._thread.start()

    def seen(self, sample: Telemetry) -> None:
        """Note a sample the viewer showed live: a jump in its mission's steps is a gap (the
        first sample of a mission starts it, wherever it is)."""
        key = (sample.uav_id, sample.mission_id)
        with self._lock:
            mission = self._missions.get(key)
            step = sample.step
            if mission is None:  # (a viewer started mid-flight shows it from here on)
                if len(self._missions) >= MAX_FOLLOWED:
                    del self._missions[next(iter(self._missions))]
                self._missions[key] = _Mission(last=step)
                return
            if step > mission.last + 1:
                if not mission.missing:
                    mission.since = time.monotonic()
                mission.missing.update(range(mission.last + 1, step))
                self._wake.set()
            mission.missing.discard(step)
            mission.last = max(mission.last, step)

    def link_back(self) -> None:
        """Ask for the steps after the last shown of every mission followed."""
        with self._lock:
            for mission in self._missions.values():
                mission.tail = True
        self._wake.set()

    def watch_link(self) -> None:
        """When the session's router came back after it was gone, :meth:`link_back` (the
        catch-up's thread calls it every :data:`LINK_POLL_S`)."""
        linked = bool(self._session.info.routers_zid())
        if linked and not self._linked:
            self.link_back()
        self._linked = linked

    def close(self) -> None:
        """Stop asking (what is in flight ends with its query)."""
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=QUERY_TIMEOUT_S + 1)

    def _run(self) -> None:
        last_round = 0.0
        while not self._stop.is_set():
            woken = self._wake.wait(LINK_POLL_S)
            self._wake.clear()
            self.watch_link()
            if not woken and time.monotonic() - last_round < self._retry_s:
                continue
            last_round = time.monotonic()
            with self._lock:
                due = [
                    (key, min(m.missing) - 1 if m.missing else m.last)
                    for key, m in self._missions.items()
                    if m.missing or m.tail
                ]
            for key, after in due:
                if self._stop.is_set():
                    return
                try:
                    self._fetch(key, after)
                except WireError as exc:  # the SDL is not answering: next round
                    log.info("telemetry of %s/%s not caught up yet: %s", *key, exc)

    def _fetch(self, key: tuple[str, str], after: int) -> None:
        """Ask for the mission's steps after ``after``, page by page until a page is empty,
        and emit those not shown."""
        uav_id, mission_id = key
        while True:
            selector = keys.sdl_telemetry(uav_id, mission_id, after)
            batch = request(self._session, selector, TelemetryBatch, timeout_s=QUERY_TIMEOUT_S)
            if not batch.samples:
                break
            with self._lock:
                mission = self._missions.get(key)
                if mission is None:
                    return
                new = [
                    s for s in batch.samples if s.step in mission.missing or s.step > mission.last
                ]
                for sample in new:
                    mission.missing.discard(sample.step)
                    mission.last = max(mission.last, sample.step)
            for sample in new:
                self._emit(sample)
            after = batch.samples[-1].step
        self._settle(key)

    def _settle(self, key: tuple[str, str]) -> None:
        """The tail was fetched; steps missing past the give-up time are reported."""
        lost: list[int] = []
        with self._lock:
            mission = self._missions.get(key)
            if mission is None:
                return
            mission.tail = False
            if mission.missing and time.monotonic() - mission.since >= self._give_up_s:
                lost = sorted(mission.missing)
                mission.missing.clear()
        if lost:
            log.warning(
                "telemetry of %s/%s: %d steps (%d-%d) are not in the SDL either",
                *key,
                len(lost),
                lost[0],
                lost[-1],
            )
            if self._on_lost is not None:
                self._on_lost(*key, lost)
