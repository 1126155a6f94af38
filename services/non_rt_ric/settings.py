"""The Non-RT RIC rApp's settings (environment variable in brackets): the Zenoh settings, its
data directory, its REST interface and bearer token, the bootstrap of an empty registry, and
the Ray cluster its trainings may run on."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, SecretStr, field_validator

from services.settings import DataDirSettings


class RappSettings(DataDirSettings):
    """What the rApp reads from ``UAVORAN_*`` variables (keyword arguments override them)."""

    rapp_host: str = "127.0.0.1"
    """Interface the Non-RT RIC rApp's REST API binds to [UAVORAN_RAPP_HOST]."""
    rapp_port: int = Field(default=8000, ge=0, le=65535)
    """Port of the rApp's REST API [UAVORAN_RAPP_PORT]; 0 picks a free port."""
    rapp_bootstrap: bool = True
    """Give an empty registry its root model when the rApp starts [UAVORAN_RAPP_BOOTSTRAP]."""
    rapp_bootstrap_root: Literal["base", "generalist"] = "generalist"
    """That root: the shipped (planning) ``generalist`` registered, or ``base`` trained from
    scratch [UAVORAN_RAPP_BOOTSTRAP_ROOT]."""
    rapp_bootstrap_episodes: int = Field(default=1200, gt=0)
    """Episode budget of a ``base`` root's training [UAVORAN_RAPP_BOOTSTRAP_EPISODES]."""
    api_token: SecretStr | None = None
    """Bearer token the rApp's mutating endpoints require [UAVORAN_API_TOKEN]; unset: the
    rApp generates one on its first start and keeps it in ``{data_dir}/api_token``."""
    ray_address: str | None = None
    """A Ray cluster (its head's ``host:port``) the rApp sends its trainings to instead of its
    local worker process [UAVORAN_RAY_ADDRESS]; unset or empty: the local worker."""

    @field_validator("ray_address", mode="before")
    @classmethod
    def _empty_is_unset(cls, value: object) -> object:
        return value or None
