"""The SDL's subscribers: telemetry (batched, fetched again from the UAVs' caches when
missed), and missions and mission results as they are published (stored with the same
idempotent rule as their uploads)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import zenoh
import zenoh.ext
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.core.db import database_unavailable
from services.shared_data_layer.storage import ingest
from services.shared_data_layer.storage.ingest import Rejected
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from uavoran.wire import durable, keys
from uavoran.wire.codec import check_encoding
from uavoran.wire.errors import WireError
from uavoran.wire.retry import retried

log = logging.getLogger(__name__)

STORE_RETRY_S = 120.0
"""How long [s] a published mission or result is tried again while the database is
unavailable (PostgreSQL restarting) before it is logged as not stored."""


def declare_telemetry(zenoh_session: zenoh.Session, writer: TelemetryWriter) -> list[Any]:
    """Subscribe to ``oran/v1/uav/*/telemetry`` with Zenoh's advanced subscriber; each
    sample is queued on ``writer``.

    History: on its declaration (the SDL's start) and whenever a UAV's publisher appears (a
    UAV started, the router back), the subscriber asks each publisher's cache for every
    sample it holds. Recovery: a jump in a publisher's sequence numbers, or a heartbeat
    announcing samples not received, makes it ask that cache for the missing ones before it
    delivers the later ones. Samples already stored are skipped by the writer. What no cache
    holds any more is reported by the sample-miss listener: counted in
    ``writer.stats.zenoh_missed`` and logged.

    A sample without a sequence number (a plain publisher: a benchmark, a tool) comes
    through a plain subscriber instead, as it is, without recovery: the advanced subscriber
    orders such samples by their timestamps, one order for every publisher behind the same
    router, and would drop those that arrive out of it. The subscribers and the listener,
    to undeclare (:func:`uavoran.wire.durable.declare_subscriber`).
    """

    def submit(sample: zenoh.Sample) -> None:
        writer.submit(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))

    def on_miss(miss: zenoh.ext.Miss) -> None:
        writer.stats.zenoh_missed += miss.nb
        log.warning(
            "%d telemetry samples of publisher %s lost: no longer in its cache (lost so far: %d)",
            miss.nb,
            miss.source,
            writer.stats.zenoh_missed,
        )

    refetch = CacheRefetch(zenoh_session, writer, submit)
    writer.on_gap = refetch.request
    return [
        *durable.declare_subscriber(
            zenoh_session, keys.uav_telemetry(keys.ANY), submit, on_miss=on_miss
        ),
        refetch,
    ]


class CacheRefetch:
    """Fetches one UAV's telemetry cache again when the writer notes a gap in its steps,
    then has the writer count what is still missing.

    The subscriber's own history is one query, sent when it is declared: a publisher whose
    route the SDL's session has not learnt yet at that moment (just after a restart) is not
    asked, and once its live samples have come, the late-publisher query's older samples are
    dropped. A query of that one UAV's cache, a moment later, gets them.
    """

    WAIT_S = 12.0
    """How long [s] the refetch listens: Zenoh's history query times out after 10 s."""

    def __init__(
        self,
        session: zenoh.Session,
        writer: TelemetryWriter,
        submit: Callable[[zenoh.Sample], None],
    ) -> None:
        self._session, self._writer, self._submit = session, writer, submit
        self._lock = threading.Lock()
        self._running: set[str] = set()
        self._again: set[str] = set()
        self._threads: list[threading.Thread] = []
        self._stopped = threading.Event()

    def request(self, uav_id: str) -> None:
        """Refetch ``uav_id``'s cache (once more after the refetch in flight, if any)."""
        with self._lock:
            if uav_id in self._running:
                self._again.add(uav_id)
                return
            self._running.add(uav_id)
            self._threads = [t for t in self._threads if t.is_alive()]
            thread = threading.Thread(target=self._run, args=(uav_id,), daemon=True)
            self._threads.append(thread)
        thread.start()

    def _run(self, uav_id: str) -> None:
        while not self._stopped.is_set():
            started = time.monotonic()
            try:
                self._refetch(uav_id)
                self._writer.resolve_gaps(uav_id, noted_before=started)
            except Exception as exc:  # (a closed session, the database down at that moment)
                log.warning("telemetry cache of %s not fetched again: %s", uav_id, exc)
                self._stopped.wait(1.0)
                with self._lock:
                    self._again.add(uav_id)
            with self._lock:
                if uav_id not in self._again:
                    self._running.discard(uav_id)
                    return
                self._again.discard(uav_id)

    def _refetch(self, uav_id: str) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            if sample.source_info is not None:
                self._submit(sample)

        subscriber = zenoh.ext.declare_advanced_subscriber(
            self._session,
            keys.uav_telemetry(uav_id),
            on_sample,
            history=zenoh.ext.HistoryConfig(),
        )
        try:
            self._stopped.wait(self.WAIT_S)
        finally:
            subscriber.undeclare()

    def undeclare(self, timeout_s: float = 10.0) -> None:
        """Stop refetching, and wait up to ``timeout_s`` [s] for the refetches in flight to
        count their gaps (the writer counts the gaps left when it stops)."""
        self._stopped.set()
        with self._lock:
            threads = list(self._threads)
        deadline = time.monotonic() + timeout_s
        for thread in threads:
            if thread.is_alive():
                thread.join(max(0.0, deadline - time.monotonic()))


def declare_published_records(
    zenoh_session: zenoh.Session, sessions: sessionmaker[Session], executor: Executor
) -> list[Any]:
    """Subscribe to ``oran/v1/uav/*/mission`` (the rApp's) and ``oran/v1/uav/*/mission/result``
    (the UAVs'), with history and recovery from their publishers' caches: what was published
    while the SDL was down or the router closed is stored when it comes back (once: storing
    is idempotent)."""
    routes = {
        keys.uav_mission(keys.ANY): keys.UploadKind.MISSIONS,
        keys.uav_mission_result(keys.ANY): keys.UploadKind.MISSION_RESULTS,
    }
    declared: list[Any] = []
    for key, kind in routes.items():
        declared += durable.declare_subscriber(
            zenoh_session, key, _storer(sessions, executor, kind), on_miss=_missed(kind)
        )
    return declared


def _missed(kind: keys.UploadKind) -> Callable[[zenoh.ext.Miss], None]:
    def on_miss(miss: zenoh.ext.Miss) -> None:
        log.warning(
            "%d %s of publisher %s not stored: no longer in its cache",
            miss.nb,
            kind.value,
            miss.source,
        )

    return on_miss


def _storer(
    sessions: sessionmaker[Session], executor: Executor, kind: keys.UploadKind
) -> Callable[[zenoh.Sample], None]:
    def store(key_expr: str, payload: bytes, encoding: str) -> None:
        try:
            check_encoding(ingest.message_type(kind), encoding)
            stored = retried(
                lambda: ingest.store(sessions, kind, payload),
                f"storing the {kind.value} on {key_expr}",
                retry_on=database_unavailable,
                give_up_s=STORE_RETRY_S,
            )
        except (Rejected, WireError) as exc:
            log.warning("%s on %s not stored: %s", kind.value, key_expr, exc)
        except Exception:
            log.exception("%s on %s not stored", kind.value, key_expr)
        else:
            if not stored.duplicate:
                log.info("%s %s stored from %s", kind.value, stored.id, key_expr)

    def on_sample(sample: zenoh.Sample) -> None:
        key_expr, encoding = str(sample.key_expr), str(sample.encoding)
        executor.submit(store, key_expr, sample.payload.to_bytes(), encoding)

    return on_sample
