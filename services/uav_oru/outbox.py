"""A UAV agent's outbox on disk: what it must deliver is written here first and removed only
once the Shared Data Layer has acknowledged it, so an agent killed at any moment (``kill -9``
included) delivers it when it starts again.

One SQLite file per UAV (``{data_dir}/uav/{uav_id}/outbox.sqlite3``) in WAL mode with
``synchronous=NORMAL``: each write is one transaction, in the operating system's hands
before the call returns, so a killed process loses none (a machine that loses power may
lose the last ones: WAL's trade for a write that costs tens of microseconds, not a disk
flush per 100-ms flight step). SQLite rather than an append-only log because delivery
removes entries out of order (a mission's telemetry, its model, its result) and the
mission in hand is a row updated in place.

What it holds:

- **Telemetry** of every flight step (appended before the sample is published), delivered
  as acknowledged ``TelemetryBatch`` uploads when the flight ends, or when the agent starts
  again. Live subscribers (the SDL, viewers) get each sample as it is published; the batch
  is what makes it stored for certain (the SDL skips the samples it has).
- **Uploads** (the fine-tuned model, its training record, the mission result), each
  removed when acknowledged.
- **The mission in hand** and the last status published for it. A restarted agent does
  not resume it (the fine-tune and the flight would start over from a state it no longer
  has): it publishes the status it had recorded if that was final, else FAILED with the
  phase and step where the agent stopped.

One agent per outbox: a second agent with the same id and data directory is refused (an
exclusive lock on the file, released when the process dies).
"""

from __future__ import annotations

import fcntl
import logging
import sqlite3
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import zenoh
from google.protobuf.message import Message

from services.uav_oru.acked import upload_until_acked
from uavoran.errors import UserError
from uavoran.wire import keys
from uavoran.wire.codec import parse
from uavoran.wire.errors import RemoteError, WireError
from uavoran.wire.messages import (
    Mission,
    MissionResult,
    MissionStatus,
    ModelArtifact,
    Telemetry,
    TelemetryBatch,
    TrainingRecord,
)

log = logging.getLogger(__name__)

TELEMETRY_BATCH_SAMPLES = 500
"""Telemetry samples per batch upload (about 60 kB: well inside the SDL's upload limit)."""

_MESSAGES: dict[keys.UploadKind, type[Message]] = {
    keys.UploadKind.MODELS: ModelArtifact,
    keys.UploadKind.TRAININGS: TrainingRecord,
    keys.UploadKind.MISSION_RESULTS: MissionResult,
}
_SCHEMA = """
CREATE TABLE IF NOT EXISTS telemetry (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    mission_id TEXT NOT NULL,
    sample BLOB NOT NULL
);
CREATE INDEX IF NOT EXISTS telemetry_mission ON telemetry (mission_id, seq);
CREATE TABLE IF NOT EXISTS uploads (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    kind TEXT NOT NULL,
    message BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS in_hand (
    mission_id TEXT PRIMARY KEY,
    mission BLOB NOT NULL,
    status BLOB
);
"""
FINAL_PHASES = frozenset(
    {
        MissionStatus.PHASE_COMPLETED,
        MissionStatus.PHASE_NOT_REACHED,
        MissionStatus.PHASE_FAILED,
    }
)
"""Phases a mission ends in."""


def outbox_path(data_dir: Path, uav_id: str) -> Path:
    """``{data_dir}/uav/{uav_id}/outbox.sqlite3``."""
    return data_dir / "uav" / keys.chunk(uav_id, "uav id") / "outbox.sqlite3"


@dataclass(frozen=True)
class InHand:
    """A mission the agent had taken and not finished, and the last status it published for
    it (None: none yet)."""

    mission: Mission
    status: MissionStatus | None


class Outbox:
    """The outbox of one UAV agent (see the module's docstring); thread-safe."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._lock_file = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 (held for life)
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock_file.close()
            raise UserError(
                f"another UAV agent holds the outbox {path}: one agent per UAV id and data "
                "directory"
            ) from None
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)
        self._lock = threading.Lock()

    def close(self) -> None:
        """Close the database and release the lock."""
        with self._lock:
            self._db.close()
        self._lock_file.close()

    # ------------------------------------------------------------------ writing
    def add_telemetry(self, sample: Telemetry) -> None:
        """Append one telemetry sample (before it is published)."""
        with self._lock:
            self._db.execute(
                "INSERT INTO telemetry (mission_id, sample) VALUES (?, ?)",
                (sample.mission_id, sample.SerializeToString()),
            )

    def take(self, mission: Mission) -> None:
        """Record ``mission`` as the one in hand."""
        with self._lock:
            self._db.execute(
                "INSERT OR REPLACE INTO in_hand (mission_id, mission, status) VALUES (?, ?, NULL)",
                (mission.mission_id, mission.SerializeToString()),
            )

    def record_status(self, status: MissionStatus) -> None:
        """Record the status about to be published for the mission in hand (nothing for a
        mission not in hand)."""
        with self._lock:
            self._db.execute(
                "UPDATE in_hand SET status = ? WHERE mission_id = ?",
                (status.SerializeToString(), status.mission_id),
            )

    def recorded_status(self, mission_id: str) -> MissionStatus | None:
        """The last status recorded for the mission in hand (None: none, or not in hand)."""
        with self._lock:
            row = self._db.execute(
                "SELECT status FROM in_hand WHERE mission_id = ?", (mission_id,)
            ).fetchone()
        return None if row is None or row[0] is None else parse(MissionStatus, row[0])

    def release(self, mission_id: str) -> None:
        """The mission ended and its last status was published: no longer in hand."""
        with self._lock:
            self._db.execute("DELETE FROM in_hand WHERE mission_id = ?", (mission_id,))

    # ------------------------------------------------------------------ delivering
    def deliver(
        self,
        session: zenoh.Session,
        kind: keys.UploadKind,
        message: Message,
        stop: threading.Event,
    ) -> None:
        """Write ``message`` to the outbox, upload it until acknowledged, remove it. An agent
        stopped (``Stopped``) or killed before the acknowledgement delivers it on its next
        start (:meth:`replay`)."""
        with self._lock:
            cursor = self._db.execute(
                "INSERT INTO uploads (kind, message) VALUES (?, ?)",
                (kind.value, message.SerializeToString()),
            )
        assert cursor.lastrowid is not None  # (an INSERT's)
        upload_until_acked(session, kind, message, stop)
        self._remove("uploads", [cursor.lastrowid])

    def deliver_telemetry(
        self, session: zenoh.Session, mission_id: str | None, stop: threading.Event
    ) -> int:
        """Upload the telemetry of ``mission_id`` (None: every mission) in acknowledged
        batches, removing each batch once acked (or refused for good: logged); returns the
        samples delivered."""
        delivered = 0
        while batch := self._telemetry_batch(mission_id):
            seqs, samples = zip(*batch, strict=True)
            try:
                upload_until_acked(
                    session, keys.UploadKind.TELEMETRY, TelemetryBatch(samples=samples), stop
                )
            except RemoteError as exc:  # refused for good: it would be refused again
                log.error("outbox: %d telemetry samples refused, dropped: %s", len(seqs), exc)
            else:
                delivered += len(samples)
            self._remove("telemetry", list(seqs))
        return delivered

    def replay(self, session: zenoh.Session, stop: threading.Event) -> int:
        """Deliver everything an earlier agent left (:meth:`deliver_telemetry` of every
        mission, then the uploads in their order); an upload the SDL refuses for good is
        logged and dropped (it would be refused again). Returns the entries delivered."""
        delivered = self.deliver_telemetry(session, None, stop)
        for seq, kind, message in self._uploads():
            try:
                upload_until_acked(session, kind, message, stop)
            except RemoteError as exc:
                log.error("outbox: %s upload refused, dropped: %s", kind.value, exc)
            else:
                delivered += 1
            self._remove("uploads", [seq])
        return delivered

    def in_hand(self) -> list[InHand]:
        """The missions an earlier agent had in hand."""
        with self._lock:
            rows = self._db.execute("SELECT mission, status FROM in_hand").fetchall()
        return [
            InHand(parse(Mission, m), None if status is None else parse(MissionStatus, status))
            for m, status in rows
        ]

    def last_step(self, mission_id: str) -> int | None:
        """The step of the mission's last telemetry sample not yet delivered (None: none)."""
        with self._lock:
            row = self._db.execute(
                "SELECT sample FROM telemetry WHERE mission_id = ? ORDER BY seq DESC LIMIT 1",
                (mission_id,),
            ).fetchone()
        return None if row is None else parse(Telemetry, row[0]).step

    def pending(self) -> dict[str, int]:
        """Entries not yet delivered: ``{"telemetry": n, "uploads": n, "in_hand": n}``."""
        with self._lock:
            return {
                table: self._db.execute(f"SELECT count(*) FROM {table}").fetchone()[0]
                for table in ("telemetry", "uploads", "in_hand")
            }

    # ------------------------------------------------------------------ internals
    def _telemetry_batch(self, mission_id: str | None) -> list[tuple[int, Telemetry]]:
        query = "SELECT seq, sample FROM telemetry"
        args: tuple[object, ...] = ()
        if mission_id is not None:
            query, args = f"{query} WHERE mission_id = ?", (mission_id,)
        with self._lock:
            rows = self._db.execute(
                f"{query} ORDER BY seq LIMIT {TELEMETRY_BATCH_SAMPLES}", args
            ).fetchall()
        return [(seq, parse(Telemetry, sample)) for seq, sample in rows]

    def _uploads(self) -> Iterator[tuple[int, keys.UploadKind, Message]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, kind, message FROM uploads ORDER BY seq"
            ).fetchall()
        for seq, kind_name, data in rows:
            try:
                kind = keys.UploadKind(kind_name)
                yield seq, kind, parse(_MESSAGES[kind], data)
            except (ValueError, KeyError, WireError) as exc:
                log.error("outbox: entry %d (%s) unreadable, dropped: %s", seq, kind_name, exc)
                self._remove("uploads", [seq])

    def _remove(self, table: str, seqs: list[int]) -> None:
        with self._lock:
            self._db.execute("BEGIN")
            self._db.executemany(f"DELETE FROM {table} WHERE seq = ?", [(s,) for s in seqs])
            self._db.execute("COMMIT")
