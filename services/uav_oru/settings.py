"""The UAV O-RU agent's settings (environment variable in brackets): the Zenoh settings, its
data directory (its outbox), its id, the pace of its flight and the cache of its telemetry."""

from __future__ import annotations

import socket

from pydantic import Field, field_validator

from services.settings import DataDirSettings

HOSTNAME = "{hostname}"
"""Placeholder in UAVORAN_UAV_ID replaced by the host name (``uav-{hostname}``: one id per
container of a scaled service)."""


class UavSettings(DataDirSettings):
    """What a UAV agent reads from ``UAVORAN_*`` variables (keyword arguments override them)."""

    uav_id: str = "uav-1"
    """Id of this UAV O-RU agent [UAVORAN_UAV_ID]: the ``{uav_id}`` of its keys; ``{hostname}``
    in it stands for this machine's host name (``uav-{hostname}`` in a container)."""
    uav_action_deadline_ms: int = Field(default=50, gt=0)
    """How long the UAV waits for the xApp's action before its local model decides [ms]
    [UAVORAN_UAV_ACTION_DEADLINE_MS]."""
    uav_step_interval_ms: int = Field(default=0, ge=0)
    """Wall time of one flight step [ms] [UAVORAN_UAV_STEP_INTERVAL_MS]: 0 flies as fast as
    the loop runs; 500 (dt = 0.5 s per 10 m step at 20 m/s) flies in real time."""
    uav_telemetry_cache_samples: int = Field(default=600, gt=0)
    """Telemetry samples the UAV keeps for subscribers that missed them
    [UAVORAN_UAV_TELEMETRY_CACHE_SAMPLES]: the SDL (re)started or the router down recovers
    an outage of up to this many steps (600: 60 s at 100 ms steps, 300 s at 500 ms); raise it
    for a faster flight or a longer outage to cover."""

    @field_validator("uav_id")
    @classmethod
    def _expand_hostname(cls, value: str) -> str:
        """``{hostname}`` -> :func:`socket.gethostname`."""
        return value.replace(HOSTNAME, socket.gethostname())
