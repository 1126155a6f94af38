"""The Near-RT RIC xApp's settings (environment variable in brackets): the Zenoh settings,
its REST interface and the most requests one forward pass answers."""

from __future__ import annotations

from pydantic import Field

from uavoran.wire.settings import ZenohSettings


class XappSettings(ZenohSettings):
    """What the xApp reads from ``UAVORAN_*`` variables (keyword arguments override them)."""

    xapp_host: str = "127.0.0.1"
    """Interface the Near-RT RIC xApp's REST API binds to [UAVORAN_XAPP_HOST]."""
    xapp_port: int = Field(default=8001, ge=0, le=65535)
    """Port of the xApp's REST API [UAVORAN_XAPP_PORT]; 0 picks a free port."""
    xapp_max_batch: int = Field(default=256, gt=0)
    """Most action requests the xApp answers with one forward pass [UAVORAN_XAPP_MAX_BATCH]."""
