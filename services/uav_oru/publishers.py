"""The UAV's publishers, declared once for the agent's life (their caches outlive each
mission): Telemetry, MissionStatus and MissionResult, each a Zenoh advanced publisher
(:mod:`uavoran.wire.durable`), so a subscriber that restarted or sat behind a closed router
(the SDL, the rApp) fetches what it missed."""

from __future__ import annotations

from dataclasses import dataclass

import zenoh
import zenoh.ext

from uavoran.wire import durable, keys

TELEMETRY_CACHE_SAMPLES = 600
"""Telemetry samples a UAV keeps for subscribers that missed them (the SDL restarted, the
router down), the default of UAVORAN_UAV_TELEMETRY_CACHE_SAMPLES: 60 s of flight at 10 Hz
(100 ms steps), twice the 30 s outage it must cover, the rest for the SDL's own start-up. A
gap longer than the cache loses its oldest samples; the SDL counts them (``/health``) and
logs them."""
STATUS_CACHE_SAMPLES = 256
"""MissionStatus messages a UAV keeps: a mission publishes about six phases plus its
fine-tuning progress (at most every 0.5 s), so this holds the last missions' statuses for an
rApp that restarts."""
RESULT_CACHE_SAMPLES = 64
"""MissionResults a UAV keeps: its last 64 missions."""


@dataclass(frozen=True)
class UavPublishers:
    """The UAV's telemetry, status and result publishers."""

    telemetry: zenoh.ext.AdvancedPublisher
    status: zenoh.ext.AdvancedPublisher
    result: zenoh.ext.AdvancedPublisher

    @classmethod
    def declare(
        cls,
        session: zenoh.Session,
        uav_id: str,
        telemetry_cache_samples: int = TELEMETRY_CACHE_SAMPLES,
    ) -> UavPublishers:
        """Declare the three publishers of ``uav_id`` on ``session``."""
        return cls(
            telemetry=durable.declare_publisher(
                session, keys.uav_telemetry(uav_id), telemetry_cache_samples
            ),
            status=durable.declare_publisher(
                session, keys.uav_mission_status(uav_id), STATUS_CACHE_SAMPLES
            ),
            result=durable.declare_publisher(
                session, keys.uav_mission_result(uav_id), RESULT_CACHE_SAMPLES
            ),
        )

    def undeclare(self) -> None:
        """Undeclare the three (their caches go with them)."""
        for publisher in (self.telemetry, self.status, self.result):
            publisher.undeclare()
