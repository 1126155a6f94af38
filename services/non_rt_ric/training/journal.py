"""The training jobs' journal: one JSON line per change of a job, appended to a file in the
rApp's data directory, so that no training is silently lost when the rApp stops or dies.

On start the rApp replays it: finished jobs come back as they were (their stages' training
records included), and a job the journal last saw queued or running, which no process runs
any more, comes back **failed**, with the reason.
"""

from __future__ import annotations

import base64
import json
import logging
import threading
from pathlib import Path
from typing import Any

from uavoran.wire.codec import parse
from uavoran.wire.errors import WireError
from uavoran.wire.messages import TrainingRecord

log = logging.getLogger(__name__)

JOURNAL_FILE = "rapp_trainings.jsonl"
"""The journal's file name in the data directory."""


class JobJournal:
    """Append-only JSON lines at ``path``; the last line of a job id is its state."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()

    def append(self, entry: dict[str, Any]) -> None:
        """Write one job's state (a JSON object with an ``id``), flushed at once."""
        line = json.dumps(entry, sort_keys=True, allow_nan=False)
        with self._lock:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a") as f:
                f.write(line + "\n")
                f.flush()

    def replay(self) -> list[dict[str, Any]]:
        """The last state of every job, in the order they were first written; an unreadable
        line (a crash mid-write) is logged and skipped."""
        if not self.path.is_file():
            return []
        states: dict[str, dict[str, Any]] = {}
        for number, line in enumerate(self.path.read_text().splitlines(), 1):
            try:
                entry = json.loads(line)
                states[entry["id"]] = entry
            except (ValueError, KeyError, TypeError):
                log.warning("%s:%d: unreadable journal line skipped", self.path, number)
        return list(states.values())


def encode_record(record: TrainingRecord) -> str:
    """A stage's TrainingRecord as journal text (base64 of its protobuf bytes)."""
    return base64.b64encode(record.SerializeToString()).decode()


def decode_record(text: str) -> TrainingRecord | None:
    """The TrainingRecord of :func:`encode_record`; None if it does not decode."""
    try:
        return parse(TrainingRecord, base64.b64decode(text))
    except (WireError, ValueError):
        return None
