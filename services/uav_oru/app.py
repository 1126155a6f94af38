"""The UAV O-RU agent service: a liveliness token, a mission subscriber, and one worker
thread flying the missions in the order they arrive.

The launcher calls :func:`main` (``uavoran serve uav``), or drives a :class:`UavAgent`
itself (``start()`` / ``stop()``, or ``with``).
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Mapping
from typing import Any

import zenoh
import zenoh.ext

from services.runtime import Service, serve
from services.uav_oru.mission import MissionRunner, Phase, now_unix_ms
from services.uav_oru.outbox import FINAL_PHASES, Outbox, outbox_path
from services.uav_oru.publishers import UavPublishers
from services.uav_oru.settings import UavSettings
from uavoran.env.scenarios import add_resolver, remove_resolver
from uavoran.env.wire import SdlScenarios
from uavoran.wire import durable, keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Mission, MissionCancel, MissionResult
from uavoran.wire.retry import Stopped
from uavoran.wire.session import open_session

log = logging.getLogger(__name__)

PUBLISHED_BEFORE_START = (
    "not flown: published before this UAV agent started (an agent that restarted does not "
    "fly its predecessor's missions); send it again"
)
"""The FAILED detail of a mission from before the agent's start."""
RESTARTED = (
    "not resumed: the UAV agent restarted while the mission was {phase}{step}; its telemetry "
    "so far is delivered from the agent's outbox; send it again"
)
"""The FAILED detail of a mission an earlier agent had in hand and did not finish."""


class UavAgent(Service):
    """One simulated UAV carrying an O-RU.

    Args:
        settings: Zenoh session, ``uav_id`` [UAVORAN_UAV_ID] and the xApp deadline
            [UAVORAN_UAV_ACTION_DEADLINE_MS].
        finetune_overrides: TrainConfig fields for its fine-tuning runs (tests use small
            evaluation sets).
    """

    name, title = "uav", "UAV agent"

    def __init__(
        self, settings: UavSettings, *, finetune_overrides: Mapping[str, Any] | None = None
    ) -> None:
        self.settings = settings
        self.uav_id = keys.chunk(settings.uav_id, "uav id")
        self._overrides = finetune_overrides
        self._missions: queue.Queue[Mission | None] = queue.Queue()
        self._seen: set[str] = set()
        self._stop = threading.Event()
        self._started_unix_ms = 0
        self.results: list[MissionResult] = []
        """Results of the missions flown so far, in order."""

    def _start(self) -> None:
        """Open Zenoh, start the mission worker, declare the liveliness token and the
        mission subscriber. A mission's scenario this UAV does not know is looked for among
        the SDL's registered scenarios."""
        self._outbox = self.opened(
            Outbox(outbox_path(self.settings.data_dir, self.uav_id)), Outbox.close
        )
        session = self.opened(open_session(self.settings), zenoh.Session.close)
        add_resolver(self.opened(SdlScenarios(session), remove_resolver))
        # publishers for the agent's life: their caches outlive each mission
        publishers = self.opened(
            UavPublishers.declare(session, self.uav_id, self.settings.uav_telemetry_cache_samples),
            UavPublishers.undeclare,
        )
        self._runner = MissionRunner(
            session,
            self.uav_id,
            self.settings.uav_action_deadline_ms,
            self._stop,
            publishers,
            self._outbox,
            self._overrides,
            self.settings.uav_step_interval_ms,
        )
        self._started_unix_ms = now_unix_ms()
        self._end_missions_in_hand()
        replay = threading.Thread(
            target=self._replay, args=(session,), name=f"{self.uav_id}-outbox"
        )
        replay.start()
        self.on_stop(replay.join)
        worker = threading.Thread(target=self._work, name=f"{self.uav_id}-missions")
        worker.start()
        self.on_stop(worker.join)
        self.on_stop(self._missions.put, None)
        self.undeclare_on_stop(
            [
                session.liveliness().declare_token(keys.uav_alive(self.uav_id)),
                *durable.declare_subscriber(
                    session, keys.uav_mission(self.uav_id), self._on_mission, on_miss=self._on_miss
                ),
                *durable.declare_subscriber(
                    session,
                    keys.uav_mission_cancel(self.uav_id),
                    self._on_cancel,
                    on_miss=self._on_miss,
                ),
            ]
        )
        # first of all: stop taking missions and abandon the one in hand
        self.on_stop(self._stop.set)
        log.info(
            "UAV %s up, waiting for missions on %s", self.uav_id, keys.uav_mission(self.uav_id)
        )

    def _on_mission(self, sample: zenoh.Sample) -> None:
        """Queue a valid mission for this UAV; log and drop anything else."""
        try:
            mission = decode(Mission, sample.payload, sample.encoding)
            keys.chunk(mission.mission_id, "mission id")
            if mission.uav_id and mission.uav_id != self.uav_id:
                raise WireError(f"mission for UAV {mission.uav_id!r}, this is {self.uav_id!r}")
        except WireError as exc:
            log.warning("mission on %s dropped: %s", sample.key_expr, exc)
            return
        if mission.mission_id in self._seen:
            log.info("mission %s already received: ignored", mission.mission_id)
            return
        self._seen.add(mission.mission_id)
        reason = self._runner.cancelled(mission.mission_id)
        if reason is not None:
            self._runner.status(mission, Phase.PHASE_FAILED, detail=f"cancelled: {reason}")
            return
        if 0 < mission.created_unix_ms < self._started_unix_ms:
            # the rApp's cache of this UAV's missions, fetched when the agent starts: one its
            # predecessor finished stays as it ended (a final phase is kept), one it had not
            # finished is lost with it, and says so instead of waiting forever
            log.warning(
                "mission %s was published before this agent started: not flown", mission.mission_id
            )
            self._runner.status(mission, Phase.PHASE_FAILED, detail=PUBLISHED_BEFORE_START)
            return
        log.info(
            "mission %s: %s, fine-tune %d episodes (queue %d)",
            mission.mission_id,
            mission.scenario,
            mission.finetune_episodes,
            self._missions.qsize(),
        )
        self._outbox.take(mission)
        self._runner.status(mission, Phase.PHASE_ACCEPTED)
        self._missions.put(mission)

    def _end_missions_in_hand(self) -> None:
        """The missions an earlier agent had in hand: each ends with the final status it had
        recorded, else FAILED (not resumed: :data:`RESTARTED`), published again."""
        for held in self._outbox.in_hand():
            mission, status = held.mission, held.status
            self._seen.add(mission.mission_id)
            if status is None or status.phase not in FINAL_PHASES:
                phase = "ACCEPTED" if status is None else Phase.Name(status.phase)[len("PHASE_") :]
                last = self._outbox.last_step(mission.mission_id)
                step = "" if last is None else f" at step {last}"
                detail = RESTARTED.format(phase=phase.lower(), step=step)
                log.warning("mission %s: %s", mission.mission_id, detail)
                status = self._runner.status_message(mission, Phase.PHASE_FAILED, detail=detail)
            self._runner.publish_status(status)
            self._outbox.release(mission.mission_id)

    def _replay(self, session: zenoh.Session) -> None:
        """Deliver what an earlier agent left in the outbox (until the agent stops)."""
        pending = self._outbox.pending()
        if not pending["telemetry"] and not pending["uploads"]:
            return
        log.info(
            "outbox: delivering %d telemetry samples and %d uploads left by an earlier agent",
            pending["telemetry"],
            pending["uploads"],
        )
        try:
            delivered = self._outbox.replay(session, self._stop)
        except Stopped:
            return
        log.info("outbox: %d entries delivered", delivered)

    def _on_cancel(self, sample: zenoh.Sample) -> None:
        """Call off a mission of this UAV (queued, in hand, or still to come)."""
        try:
            cancel = decode(MissionCancel, sample.payload, sample.encoding)
            keys.chunk(cancel.mission_id, "mission id")
            if cancel.uav_id and cancel.uav_id != self.uav_id:
                raise WireError(f"cancel for UAV {cancel.uav_id!r}, this is {self.uav_id!r}")
        except WireError as exc:
            log.warning("cancel on %s dropped: %s", sample.key_expr, exc)
            return
        log.warning("mission %s cancelled: %s", cancel.mission_id, cancel.reason)
        self._runner.cancel(cancel.mission_id, cancel.reason or "cancelled by the operator")

    def _on_miss(self, miss: zenoh.ext.Miss) -> None:
        log.warning(
            "%d missions of publisher %s lost: no longer in the rApp's cache", miss.nb, miss.source
        )

    def _work(self) -> None:
        while (mission := self._missions.get()) is not None:
            result = self._runner.run(mission)
            if result is not None:
                self.results.append(result)
                log.info(
                    "mission %s done: reached=%s, %d steps, cost %.1f (optimum %.1f), "
                    "%d xApp / %d local actions",
                    result.mission_id,
                    result.reached,
                    result.steps,
                    result.cost,
                    result.optimal_cost,
                    result.xapp_actions,
                    result.local_fallback_actions,
                )


def main() -> int:
    """``uavoran serve uav``: one UAV agent with the settings of the environment until
    SIGINT or SIGTERM."""
    return serve(UavAgent(UavSettings()))
