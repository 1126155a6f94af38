"""Telemetry ingest in batches: samples queue in memory and a writer thread inserts them,
one transaction per batch, when ``batch_size`` are waiting or ``flush_interval_s`` passed.

Each ``(uav, mission, step)`` is stored once: a sample received again (the history a
restarted SDL fetches from the UAVs' caches, a recovery that overlaps) is a duplicate, not a
second row. A mission's steps run 0, 1, 2, ... and reach the SDL in order (Zenoh's advanced
subscriber delivers each publisher's samples in sequence): a jump past the next step is a
gap. The SDL then fetches that UAV's cache again (``on_gap``); what is still not stored
after that (:meth:`TelemetryWriter.resolve_gaps`) is a hole the cache could not fill,
counted in :attr:`TelemetryStats.missing_steps` and logged. While the database is
unavailable (PostgreSQL restarting) the samples stay queued and the writer tries again with
back-off."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.core.db import database_unavailable
from services.shared_data_layer.storage.tables import ID_LENGTH, TelemetryRow
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Telemetry, TelemetryBatch
from uavoran.wire.retry import Backoff

log = logging.getLogger(__name__)

_FIELDS = tuple(
    f.name for f in Telemetry.DESCRIPTOR.fields if f.name not in ("uav_id", "mission_id")
)
_OPTIONAL = tuple(f.name for f in Telemetry.DESCRIPTOR.fields if f.has_presence)


@dataclass
class TelemetryStats:
    """Counters since start: samples received, rows written, samples received again (not
    written twice), refused, lost to a failed write, steps missing from a mission's
    telemetry (never received: past the UAV's cache), samples Zenoh's sample-miss
    detection reported lost for good (the publisher's cache no longer held them), samples
    received in acknowledged batch uploads (UAV agents' outboxes), and the rows those uploads
    added (steps the live stream had lacked: a step counted in ``missing_steps`` and then
    delivered by the UAV's outbox is in both; the new rows count in ``written`` too)."""

    received: int = 0
    written: int = 0
    duplicates: int = 0
    rejected: int = 0
    failed: int = 0
    missing_steps: int = 0
    zenoh_missed: int = 0
    uploaded: int = 0
    recovered: int = 0


def telemetry_row(key_expr: str, payload: bytes, encoding: str) -> dict[str, Any]:
    """The row of one telemetry sample; WireError if it breaks the contract."""
    sample = decode(Telemetry, payload, encoding)
    uav_id = keys.uav_id_of(key_expr)
    if sample.uav_id and sample.uav_id != uav_id:
        raise WireError(f"telemetry of {sample.uav_id!r} published on {key_expr!r}")
    return _row(sample, uav_id)


def _row(sample: Telemetry, uav_id: str) -> dict[str, Any]:
    keys.chunk(uav_id, "uav id")
    keys.chunk(sample.mission_id, "mission id")  # (a NUL would fail a PostgreSQL batch)
    if sample.model_id:
        keys.chunk(sample.model_id, "model id")
    if max(len(uav_id), len(sample.mission_id), len(sample.model_id)) > ID_LENGTH:
        raise WireError(f"telemetry ids longer than {ID_LENGTH} characters")
    row = {name: getattr(sample, name) for name in _FIELDS}
    for name in _OPTIONAL:  # a measurement the sample does not carry is stored as NULL
        if not sample.HasField(name):
            row[name] = None
    row["uav_id"] = uav_id
    row["mission_id"] = sample.mission_id
    return row


RETRY_FIRST_S = 0.2
"""First wait [s] before a write is tried again on an unavailable database."""
RETRY_MAX_S = 5.0
"""Longest wait [s] between tries on an unavailable database."""


@dataclass(frozen=True)
class Gap:
    """Steps ``first_step``..``last_step`` of a mission that did not arrive before a later
    one (noted at ``noted_at``, ``time.monotonic()``)."""

    uav_id: str
    mission_id: str
    first_step: int
    last_step: int
    noted_at: float

    @property
    def steps(self) -> int:
        """How many steps the gap spans."""
        return self.last_step - self.first_step + 1


class DatabaseUnavailable(Exception):
    """The batch was not written: the database could not be reached."""


class TelemetryWriter:
    """Queues telemetry samples (:meth:`submit`, cheap, from Zenoh's callback threads) and
    writes them in batches from its own thread; :meth:`stop` writes what is left."""

    def __init__(
        self, sessions: sessionmaker[Session], *, batch_size: int, flush_interval_s: float
    ) -> None:
        """``batch_size``: rows per transaction at most; ``flush_interval_s`` [s]: longest
        wait of a queued sample."""
        self._sessions = sessions
        self._batch_size = batch_size
        self._interval_s = flush_interval_s
        self._queue: deque[tuple[str, bytes, str]] = deque()
        self._wake = threading.Event()
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._write_lock = threading.Lock()
        self._count_lock = threading.Lock()
        self._last_step: dict[tuple[str, str], int] = {}
        self._gaps: list[Gap] = []
        self.on_gap: Callable[[str], None] | None = None
        """Told the UAV id of each gap noted (the SDL fetches that UAV's cache again)."""
        self.stats = TelemetryStats()

    def submit(self, key_expr: str, payload: bytes, encoding: str) -> None:
        """Queue one sample as received (decoded later, on the writer thread)."""
        self._queue.append((key_expr, payload, encoding))
        with self._count_lock:
            self.stats.received += 1
        if len(self._queue) >= self._batch_size:
            self._wake.set()

    def start(self) -> None:
        """Start the writer thread."""
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="sdl-telemetry", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the writer thread after writing every queued sample (lost, counted and
        logged, when the database is unavailable)."""
        self._stopping = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        try:
            self.flush()
            self.resolve_gaps()
        except DatabaseUnavailable as exc:
            self.stats.failed += len(self._queue)
            log.error(
                "%d telemetry samples lost at stop: database unavailable (%s)",
                len(self._queue),
                exc,
            )
            self._queue.clear()

    def flush(self) -> int:
        """Write every queued sample now; returns the number of rows written. When the
        database is unavailable the batch goes back to the head of the queue and the flush
        stops (the writer thread tries again after a back-off)."""
        written = 0
        with self._write_lock:
            while self._queue:
                batch = self._take()
                try:
                    written += self._write(batch)
                except DatabaseUnavailable:
                    self._queue.extendleft(reversed(batch))
                    raise
        return written

    def _take(self) -> list[tuple[str, bytes, str]]:
        batch = []
        for _ in range(min(self._batch_size, len(self._queue))):
            batch.append(self._queue.popleft())
        return batch

    def _run(self) -> None:
        wait_s, backoff = self._interval_s, Backoff(RETRY_FIRST_S, RETRY_MAX_S)
        while not self._stopping:
            self._wake.wait(wait_s)
            self._wake.clear()
            try:
                self.flush()
            except DatabaseUnavailable as exc:
                wait_s = backoff.next_s()
                log.warning(
                    "database unavailable (%s): %d telemetry samples kept, retrying in %.1f s",
                    exc,
                    len(self._queue),
                    wait_s,
                )
            else:
                wait_s = self._interval_s
                backoff.reset()

    def _write(self, batch: list[tuple[str, bytes, str]]) -> int:
        rows = []
        for key_expr, payload, encoding in batch:
            try:
                rows.append(telemetry_row(key_expr, payload, encoding))
            except WireError as exc:
                self.stats.rejected += 1
                log.warning("telemetry sample on %s refused: %s", key_expr, exc)
        if not rows:
            return 0
        try:
            written = self._insert(rows)
        except DatabaseUnavailable:
            raise
        except Exception:
            self.stats.failed += len(rows)
            log.exception("could not write %d telemetry rows; they are lost", len(rows))
            return 0
        self.stats.duplicates += len(rows) - written
        return written

    def _insert(self, rows: list[dict[str, Any]]) -> int:
        """Insert ``rows`` in one transaction, each (uav, mission, step) once; returns the
        number of rows new to the store."""
        try:
            with self._sessions() as session, session.begin():
                self._check_steps(session, rows)
                # (RETURNING names the rows inserted: psycopg's rowcount counts skipped ones)
                written = len(session.connection().execute(_insert_once(session), rows).all())
        except Exception as exc:
            if database_unavailable(exc):
                raise DatabaseUnavailable(str(exc).splitlines()[0]) from exc
            raise
        self.stats.written += written
        return written

    def store_batch(self, batch: TelemetryBatch) -> int:
        """Store an uploaded batch now, in one transaction (a UAV agent's outbox: the upload
        is acknowledged only once this returns); the samples already stored are skipped.
        Returns the number of rows new to the store.

        Raises:
            WireError: a sample breaks the contract (the whole batch is refused).
            DatabaseUnavailable: the database could not be reached (the UAV tries again).
        """
        rows = []
        for sample in batch.samples:
            if not sample.uav_id:
                raise WireError(f"telemetry step {sample.step} of a batch names no uav_id")
            rows.append(_row(sample, sample.uav_id))
        if not rows:
            return 0
        with self._write_lock:
            written = self._insert(rows)
        with self._count_lock:
            self.stats.uploaded += len(rows)
            self.stats.recovered += written
        return written

    def _check_steps(self, session: Session, rows: list[dict[str, Any]]) -> None:
        """Note the steps missing before each row of its mission (the first row of a mission
        this SDL has not seen since its start continues the stored ones) as a gap, and tell
        ``on_gap``; :meth:`resolve_gaps` counts what stays missing."""
        for row in rows:
            mission = (row["uav_id"], row["mission_id"])
            last = self._last_step.get(mission)
            if last is None:
                stored = session.scalar(
                    select(func.max(TelemetryRow.step)).where(
                        TelemetryRow.uav_id == mission[0], TelemetryRow.mission_id == mission[1]
                    )
                )
                last = -1 if stored is None else stored
            step = row["step"]
            if step > last + 1:
                with self._count_lock:
                    self._gaps.append(Gap(*mission, last + 1, step - 1, time.monotonic()))
                if self.on_gap is not None:
                    self.on_gap(mission[0])
            self._last_step[mission] = max(last, step)

    def resolve_gaps(self, uav_id: str | None = None, noted_before: float = math.inf) -> int:
        """Write what is queued, then count the steps of the gaps noted before
        ``noted_before`` (``time.monotonic()``) of ``uav_id`` (None: every UAV) that are
        still not stored in :attr:`TelemetryStats.missing_steps`, each logged; returns
        that count."""
        self.flush()
        with self._count_lock:
            due = [
                g
                for g in self._gaps
                if (uav_id is None or g.uav_id == uav_id) and g.noted_at < noted_before
            ]
            self._gaps = [g for g in self._gaps if g not in due]
        try:
            with self._sessions() as session:
                stored = [self._stored_steps(session, gap) for gap in due]
        except BaseException:
            with self._count_lock:  # not counted: counted by the next call
                self._gaps = due + self._gaps
            raise
        missing = 0
        for gap, steps in zip(due, stored, strict=True):
            lost = gap.steps - steps
            missing += lost
            self._log_gap(gap, lost)
        with self._count_lock:
            self.stats.missing_steps += missing
        return missing

    @staticmethod
    def _stored_steps(session: Session, gap: Gap) -> int:
        """How many of ``gap``'s steps are stored."""
        stored = session.scalar(
            select(func.count())
            .select_from(TelemetryRow)
            .where(
                TelemetryRow.uav_id == gap.uav_id,
                TelemetryRow.mission_id == gap.mission_id,
                TelemetryRow.step.between(gap.first_step, gap.last_step),
            )
        )
        return int(stored or 0)

    def _log_gap(self, gap: Gap, lost: int) -> None:
        if lost == 0:
            log.info(
                "telemetry of UAV %s, mission %s: steps %d-%d fetched again from its cache",
                gap.uav_id,
                gap.mission_id,
                gap.first_step,
                gap.last_step,
            )
            return
        log.warning(
            "telemetry of UAV %s, mission %s: %d of steps %d-%d missing, not received and no "
            "longer in the UAV's cache (missing steps so far: %d)",
            gap.uav_id,
            gap.mission_id,
            lost,
            gap.first_step,
            gap.last_step,
            self.stats.missing_steps + lost,
        )


def _insert_once(session: Session) -> Any:
    """INSERT of telemetry rows that skips a row whose (uav, mission, step) is stored."""
    dialect = session.get_bind().dialect.name
    inserts: dict[str, Callable[[type[TelemetryRow]], postgresql.Insert | sqlite.Insert]] = {
        "postgresql": postgresql.insert,
        "sqlite": sqlite.insert,
    }
    insert = inserts[dialect]
    return (
        insert(TelemetryRow)
        .on_conflict_do_nothing(index_elements=["uav_id", "mission_id", "step"])
        .returning(TelemetryRow.id)
    )
