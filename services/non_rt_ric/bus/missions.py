"""Missions: published to their UAV on ``oran/v1/uav/{uav_id}/mission`` and followed from
what the UAVs publish: ``MissionStatus`` phases, ``Telemetry`` (flying, the positions so far)
and the ``MissionResult`` (completed when it reached its target, not reached when it did
not: logged as a warning). Samples that do not decode, or whose UAV disagrees with their
key, are logged and dropped; samples of missions this rApp did not publish are ignored.

Nothing is lost when the rApp or the router restarts: missions are published through one
advanced publisher per UAV (:mod:`uavoran.wire.durable`, a cache of its last
:data:`MISSION_CACHE_SAMPLES`), statuses and results are subscribed to with history and
recovery from the UAVs' caches, and each mission is journaled when published and when final
(``{data_dir}/rapp_missions.jsonl``), so a restarted rApp lists every mission it published,
catches up on the statuses and results its UAVs still hold, and publishes again the missions
that are not final (its predecessor's cache of them is gone). Telemetry positions come live
(a plain subscriber) and, for what the link missed, from the SDL (the UAV feed's catch-up)."""

from __future__ import annotations

import copy
import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, TypeVar

import zenoh
import zenoh.ext
from google.protobuf.message import Message

from services.non_rt_ric.core.journal import Journal, decode_message, encode_message
from uavoran.wire import durable, keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Mission, MissionCancel, MissionResult, MissionStatus, Telemetry

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)

MAX_TRACKED_STEPS = 100_000
"""Most telemetry positions kept per mission."""
ACCEPT_DEADLINE_S = 120.0
"""A mission no UAV has accepted this long after this rApp published it fails, with the
reason (its UAV is not up, or never got it) [s]."""
NOT_ACCEPTED = (
    "not accepted: {uav} did not take the mission within {deadline:g} s of its publication "
    "(is it up? GET /v1/uavs lists the UAVs that are); send it again"
)
"""The FAILED detail of a mission past :data:`ACCEPT_DEADLINE_S`."""
MISSION_CACHE_SAMPLES = 16
"""Missions the rApp keeps per UAV for a UAV that missed them (the router down)."""


class MissionPhase(StrEnum):
    """Where a mission is, in the order it goes (``failed`` can end any phase); a flown
    mission ends ``completed`` (its target reached) or ``not_reached`` (S_max steps flown
    without reaching it)."""

    PUBLISHED = "published"
    ACCEPTED = "accepted"
    DOWNLOADING = "downloading"
    FINETUNING = "finetuning"
    UPLOADING = "uploading"
    FLYING = "flying"
    COMPLETED = "completed"
    FAILED = "failed"
    NOT_REACHED = "not_reached"

    @property
    def final(self) -> bool:
        """Whether nothing comes after it."""
        return self in (MissionPhase.COMPLETED, MissionPhase.FAILED, MissionPhase.NOT_REACHED)

    @classmethod
    def of_status(cls, phase: int) -> MissionPhase | None:
        """The phase of a ``MissionStatus.Phase`` value; None for ``PHASE_UNSPECIFIED`` and
        values this version does not know."""
        try:
            name = MissionStatus.Phase.Name(phase).removeprefix("PHASE_").lower()
        except ValueError:  # a phase this version does not know
            return None
        return None if name == "unspecified" else cls(name)


_ORDER = list(MissionPhase)


def _now_ms() -> int:
    return int(time.time() * 1e3)


@dataclass
class TrackedMission:
    """A published mission and what is known of it since.

    Attributes:
        mission: the Mission as published (target p* included).
        altitude_m: p*'s altitude [m].
        served_users, served_fraction: users p* serves (of those the target came from).
        phase: where it is.
        detail: the UAV's note or failure reason.
        model_id: the model the UAV uses (from its status and telemetry).
        episodes_done, episodes_budget: its fine-tuning progress.
        positions_m: telemetry positions [m] by flight step.
        result: the MissionResult once it came.
        updated_unix_ms: last change [ms since the Unix epoch].
    """

    mission: Mission
    altitude_m: float
    served_users: int
    served_fraction: float
    phase: MissionPhase = MissionPhase.PUBLISHED
    detail: str = ""
    model_id: str = ""
    episodes_done: int = 0
    episodes_budget: int = 0
    positions_m: dict[int, tuple[float, float]] = field(default_factory=dict)
    result: MissionResult | None = None
    updated_unix_ms: int = field(default_factory=_now_ms)

    @property
    def trajectory_xy_m(self) -> list[tuple[float, float]]:
        """Positions flown [m]: the result's trajectory, else the telemetry's so far."""
        if self.result is not None and len(self.result.trajectory):
            return [(p.x_m, p.y_m) for p in self.result.trajectory]
        return [self.positions_m[step] for step in sorted(self.positions_m)]

    def advance(self, phase: MissionPhase) -> None:
        """Move on to ``phase`` unless the mission is already there or beyond."""
        if self.phase.final:
            return
        if phase.final or _ORDER.index(phase) > _ORDER.index(self.phase):
            self.phase = phase


class MissionBoard:
    """The missions this rApp published, kept up to date from the UAVs' samples.

    Args:
        session: the rApp's Zenoh session.
        journal: where missions are journaled; the missions it holds are listed again.
    """

    def __init__(self, session: zenoh.Session, journal: Journal) -> None:
        self._session = session
        self._journal = journal
        self._missions: dict[str, TrackedMission] = {}
        self._publishers: dict[str, zenoh.ext.AdvancedPublisher] = {}
        self._cancels: dict[str, zenoh.ext.AdvancedPublisher] = {}
        self._published_at: dict[str, float] = {}
        self._lock = threading.Lock()
        self._closed = threading.Event()
        for entry in journal.replay():
            tracked = _from_entry(entry)
            if tracked is None:
                log.warning("mission %r: unreadable journal entry skipped", entry.get("id"))
            else:
                self._missions[tracked.mission.mission_id] = tracked

    def declare(self) -> list[Any]:
        """Subscribe to every UAV's mission status and result (with their caches' history)
        and telemetry (live)."""
        durable_routes: list[tuple[str, type[Message], Callable]] = [
            (keys.uav_mission_status(keys.ANY), MissionStatus, self._on_status),
            (keys.uav_mission_result(keys.ANY), MissionResult, self._on_result),
        ]
        declared: list[Any] = [
            self._session.declare_subscriber(
                keys.uav_telemetry(keys.ANY), decoding(Telemetry, self.track_telemetry)
            )
        ]
        for key, message_type, handler in durable_routes:
            declared += durable.declare_subscriber(
                self._session, key, decoding(message_type, handler), on_miss=_log_miss
            )
        self._publish_again()
        threading.Thread(
            target=self._expire_loop, name="rapp-mission-deadline", daemon=True
        ).start()
        return declared

    def _expire_loop(self) -> None:
        while not self._closed.wait(5.0):
            self.expire_unaccepted()

    def expire_unaccepted(self, now: float | None = None) -> list[str]:
        """Fail every mission still ``published`` :data:`ACCEPT_DEADLINE_S` after this rApp
        published it (the board checks every 5 s); returns their ids."""
        now = time.monotonic() if now is None else now
        expired = []
        with self._lock:
            for mission_id, tracked in self._missions.items():
                published = self._published_at.get(mission_id)
                late = published is not None and now - published > ACCEPT_DEADLINE_S
                if tracked.phase is MissionPhase.PUBLISHED and late:
                    tracked.advance(MissionPhase.FAILED)
                    tracked.detail = NOT_ACCEPTED.format(
                        uav=tracked.mission.uav_id, deadline=ACCEPT_DEADLINE_S
                    )
                    self._journal.append(_entry(tracked))
                    expired.append(mission_id)
        for mission_id in expired:
            log.warning("mission %s failed: no UAV accepted it", mission_id)
        return expired

    def _publish_again(self) -> None:
        """Publish again the journaled missions that are not final: an earlier rApp's cache
        of them went with it, and a mission its UAV had not received would wait forever. A
        UAV agent that has it (or had it in hand when it restarted) ignores it; a new one
        fails it with the reason; one that never got it flies it."""
        with self._lock:
            pending = [t.mission for t in self._missions.values() if not t.phase.final]
        for mission in pending:
            self._published_at[mission.mission_id] = time.monotonic()
            durable.publish(self._publisher(mission.uav_id), mission)
        if pending:
            log.info(
                "%d missions not final before this rApp started: published again", len(pending)
            )

    def _publisher(self, uav_id: str) -> zenoh.ext.AdvancedPublisher:
        """The mission publisher of ``uav_id`` (declared on first use)."""
        with self._lock:
            publisher = self._publishers.get(uav_id)
            if publisher is None:
                publisher = durable.declare_publisher(
                    self._session, keys.uav_mission(uav_id), MISSION_CACHE_SAMPLES
                )
                self._publishers[uav_id] = publisher
            return publisher

    def close(self) -> None:
        """Undeclare the mission publishers; stop the deadline checks."""
        self._closed.set()
        with self._lock:
            publishers = [*self._publishers.values(), *self._cancels.values()]
            self._publishers, self._cancels = {}, {}
        for publisher in publishers:
            publisher.undeclare()

    def publish(self, tracked: TrackedMission) -> None:
        """Track and journal ``tracked``, and publish its Mission to its UAV."""
        mission = tracked.mission
        with self._lock:
            self._missions[mission.mission_id] = tracked
            self._published_at[mission.mission_id] = time.monotonic()
            self._journal.append(_entry(tracked))
        durable.publish(self._publisher(mission.uav_id), mission)
        log.info(
            "mission %s published to %s: %s, target (%.0f, %.0f) m",
            mission.mission_id,
            mission.uav_id,
            mission.scenario,
            mission.target.x_m,
            mission.target.y_m,
        )

    def cancel(self, mission_id: str, reason: str) -> TrackedMission | None:
        """Call ``mission_id`` off: a MissionCancel to its UAV (through a publisher with a
        cache, so a UAV behind a closed router gets it too), which stops it where it is and
        fails it with ``reason``; one no UAV has accepted yet fails here at once. A copy of
        the mission; None if unknown.

        Raises:
            ValueError: the mission has ended already.
        """
        with self._lock:
            tracked = self._missions.get(mission_id)
            if tracked is None:
                return None
            if tracked.phase.final:
                raise ValueError(f"mission {mission_id!r} has ended already ({tracked.phase})")
            mission = tracked.mission
            if tracked.phase is MissionPhase.PUBLISHED:
                tracked.advance(MissionPhase.FAILED)
                tracked.detail = f"cancelled: {reason}"
                self._journal.append(_entry(tracked))
            else:
                tracked.detail = f"cancel requested: {reason}"
            view = copy.deepcopy(tracked)
            publisher = self._cancels.get(mission.uav_id)
            if publisher is None:
                key = keys.uav_mission_cancel(mission.uav_id)
                publisher = durable.declare_publisher(self._session, key, MISSION_CACHE_SAMPLES)
                self._cancels[mission.uav_id] = publisher
        message = MissionCancel(
            mission_id=mission_id,
            uav_id=mission.uav_id,
            reason=reason,
            time_unix_ms=int(time.time() * 1e3),
        )
        durable.publish(publisher, message)
        log.warning("mission %s cancelled: %s", mission_id, reason)
        return view

    def get(self, mission_id: str) -> TrackedMission | None:
        """A copy of one mission, None if unknown."""
        with self._lock:
            tracked = self._missions.get(mission_id)
            return copy.deepcopy(tracked) if tracked is not None else None

    def list(self) -> list[TrackedMission]:
        """Copies of every mission, newest first."""
        with self._lock:
            return copy.deepcopy(list(reversed(self._missions.values())))

    def counts(self) -> dict[str, int]:
        """How many of this rApp's missions are in each phase (every phase named)."""
        counts = dict.fromkeys(MissionPhase, 0)
        with self._lock:
            for tracked in self._missions.values():
                counts[tracked.phase] += 1
        return {str(phase): n for phase, n in counts.items()}

    def _on_status(self, uav_id: str, status: MissionStatus) -> None:
        with self._tracked(uav_id, status.uav_id, status.mission_id) as tracked:
            if tracked is None:
                return
            if tracked.phase.final:
                return  # a status fetched again from the UAV's cache
            phase = MissionPhase.of_status(status.phase)
            if phase is not None:
                tracked.advance(phase)
            tracked.detail = status.detail or tracked.detail
            tracked.model_id = status.model_id or tracked.model_id
            if status.episodes_budget:
                tracked.episodes_done = status.episodes_done
                tracked.episodes_budget = status.episodes_budget
            if tracked.phase.final:
                self._journal.append(_entry(tracked))

    def track_telemetry(self, uav_id: str, sample: Telemetry) -> None:
        """Follow a mission's flight: its phase and its positions so far (live, or caught
        up from the SDL by the UAV feed)."""
        with self._tracked(uav_id, sample.uav_id, sample.mission_id) as tracked:
            if tracked is None:
                return
            tracked.advance(MissionPhase.FLYING)
            tracked.model_id = sample.model_id or tracked.model_id
            if len(tracked.positions_m) < MAX_TRACKED_STEPS:
                tracked.positions_m[sample.step] = (sample.x_m, sample.y_m)

    def _on_result(self, uav_id: str, result: MissionResult) -> None:
        with self._tracked(uav_id, result.uav_id, result.mission_id) as tracked:
            if tracked is None or tracked.result is not None:
                return  # (a result fetched again from the UAV's cache)
            tracked.result = result
            tracked.model_id = result.model_id or tracked.model_id
            tracked.advance(MissionPhase.COMPLETED if result.reached else MissionPhase.NOT_REACHED)
            if tracked.phase in (MissionPhase.COMPLETED, MissionPhase.NOT_REACHED):
                tracked.detail = outcome_detail(result)  # (not the flight's "flying ...")
            self._journal.append(_entry(tracked))
            if result.reached:
                log.info("mission %s completed: target reached", result.mission_id)
                return
            log.warning(
                "mission %s NOT REACHED: %d steps flown without reaching the target "
                "(cost %.1f, optimum %.1f) with model %s",
                result.mission_id,
                result.steps,
                result.cost,
                result.optimal_cost,
                result.model_id,
            )

    @contextmanager
    def _tracked(
        self, key_uav_id: str, sample_uav_id: str, mission_id: str
    ) -> Iterator[TrackedMission | None]:
        """The mission a sample is about, to update under the lock; None when it is not one
        of this rApp's, or the sample's UAV is not the mission's (logged)."""
        with self._lock:
            tracked = self._missions.get(mission_id)
            if tracked is not None and not key_uav_id == sample_uav_id == tracked.mission.uav_id:
                log.warning(
                    "mission %s: sample of UAV %r on the key of %r dropped (the mission's UAV "
                    "is %r)",
                    mission_id,
                    sample_uav_id,
                    key_uav_id,
                    tracked.mission.uav_id,
                )
                tracked = None
            if tracked is not None:
                tracked.updated_unix_ms = _now_ms()
            yield tracked


def _entry(tracked: TrackedMission) -> dict[str, Any]:
    """A mission's journal entry: what was published, and how it ended (once final)."""
    return {
        "id": tracked.mission.mission_id,
        "mission": encode_message(tracked.mission),
        "altitude_m": tracked.altitude_m,
        "served_users": tracked.served_users,
        "served_fraction": tracked.served_fraction,
        "phase": str(tracked.phase),
        "detail": tracked.detail,
        "model_id": tracked.model_id,
        "result": encode_message(tracked.result) if tracked.result is not None else None,
        "updated_unix_ms": tracked.updated_unix_ms,
    }


def _from_entry(entry: dict[str, Any]) -> TrackedMission | None:
    """The mission of a journal entry; None when it does not read."""
    try:
        mission = decode_message(Mission, entry["mission"])
        result = decode_message(MissionResult, entry["result"]) if entry["result"] else None
        if mission is None or (entry["result"] and result is None):
            return None
        return TrackedMission(
            mission,
            float(entry["altitude_m"]),
            int(entry["served_users"]),
            float(entry["served_fraction"]),
            phase=MissionPhase(entry["phase"]),
            detail=str(entry["detail"]),
            model_id=str(entry["model_id"]),
            result=result,
            updated_unix_ms=int(entry["updated_unix_ms"]),
        )
    except (KeyError, TypeError, ValueError):
        return None


def outcome_detail(result: MissionResult) -> str:
    """The detail of a flown mission's final phase, from its result."""
    cost = f"cost {result.cost:.1f}" + (
        f" (optimum {result.optimal_cost:.1f})" if result.HasField("optimal_cost") else ""
    )
    if result.reached:
        return f"reached in {result.steps} steps, {cost}, model {result.model_id}"
    return f"not reached: {result.steps} steps flown, {cost}, model {result.model_id}"


def _log_miss(miss: zenoh.ext.Miss) -> None:
    log.warning(
        "%d mission statuses or results of publisher %s lost: no longer in its cache",
        miss.nb,
        miss.source,
    )


def decoding(
    message_type: type[M], handler: Callable[[str, M], None]
) -> Callable[[zenoh.Sample], None]:
    """A subscriber callback decoding ``message_type`` and passing the key's UAV id to
    ``handler``; malformed samples are logged and dropped."""

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            uav_id = keys.uav_id_of(str(sample.key_expr))
            message = decode(message_type, sample.payload, sample.encoding)
        except WireError as exc:
            log.warning("sample on %s dropped: %s", sample.key_expr, exc)
            return
        handler(uav_id, message)

    return on_sample
