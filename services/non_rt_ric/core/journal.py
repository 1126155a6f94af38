"""The rApp's journals: one JSON line per change of a training job or a mission, appended to
a file in the rApp's data directory, so that neither is silently lost when the rApp stops or
dies.

On start the rApp replays them: finished jobs come back as they were (their stages' training
records included), and a job the journal last saw queued or running, which no process runs
any more, comes back **failed**, with the reason; missions come back as last journaled (when
published, when final) and catch up from what their UAVs still hold.
"""

from __future__ import annotations

import base64
import json
import logging
import threading
from pathlib import Path
from typing import Any, TypeVar

from google.protobuf.message import Message

from uavoran.wire.codec import parse
from uavoran.wire.errors import WireError

log = logging.getLogger(__name__)

TRAININGS_JOURNAL = "rapp_trainings.jsonl"
"""The training jobs' journal, in the data directory."""
MISSIONS_JOURNAL = "rapp_missions.jsonl"
"""The missions' journal, in the data directory."""
M = TypeVar("M", bound=Message)


class Journal:
    """Append-only JSON lines at ``path``; the last line of an id is its state."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()

    def append(self, entry: dict[str, Any]) -> None:
        """Write one state (a JSON object with an ``id``), flushed at once."""
        line = json.dumps(entry, sort_keys=True, allow_nan=False)
        with self._lock:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a") as f:
                f.write(line + "\n")
                f.flush()

    def replay(self) -> list[dict[str, Any]]:
        """The last state of every id, in the order they were first written; an unreadable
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


def encode_message(message: Message) -> str:
    """A protobuf message as journal text (base64 of its bytes)."""
    return base64.b64encode(message.SerializeToString()).decode()


def decode_message(message_type: type[M], text: str) -> M | None:
    """The message of :func:`encode_message`; None if it does not decode."""
    try:
        return parse(message_type, base64.b64decode(text))
    except (WireError, ValueError):
        return None
