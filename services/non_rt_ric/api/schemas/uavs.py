"""Schemas of ``/v1/uavs``."""

from __future__ import annotations

from pydantic import BaseModel, Field


class UavList(BaseModel):
    """``GET /v1/uavs``: the UAV agents that are up."""

    uavs: list[str] = Field(description="ids whose liveliness token is up, sorted")
