"""System settings, one pydantic-settings class read from ``UAVORAN_*`` environment variables.

Every service and the launcher build one :class:`Settings` (``Settings()`` reads the
environment; keyword arguments override it). List values (``UAVORAN_ZENOH_CONNECT``,
``UAVORAN_ZENOH_LISTEN``) are comma-separated endpoints or a JSON list.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

ZenohMode = Literal["peer", "client", "router"]
Endpoints = Annotated[list[str], NoDecode]

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the system's Zenoh router listens and every service connects by default."""

HOSTNAME = "{hostname}"
"""Placeholder in UAVORAN_UAV_ID replaced by the host name (``uav-{hostname}``: one id per
container of a scaled service)."""


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/uavoran``, that is ``~/.local/share/uavoran`` by default."""
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "uavoran"


class Settings(BaseSettings):
    """Settings of every part of the system (environment variable in brackets): Zenoh,
    storage, the Shared Data Layer, the rApp, the xApp and the UAV agent."""

    model_config = SettingsConfigDict(
        env_prefix="UAVORAN_", extra="ignore", use_attribute_docstrings=True
    )

    zenoh_mode: ZenohMode = "client"
    """Zenoh session mode [UAVORAN_ZENOH_MODE]: services are clients of the system's router.
    In ``router`` mode the endpoint defaults swap: listen on ``tcp/127.0.0.1:7447``, connect
    nowhere (unless UAVORAN_ZENOH_LISTEN / UAVORAN_ZENOH_CONNECT say otherwise)."""
    zenoh_connect: Endpoints = Field(default_factory=lambda: [DEFAULT_ROUTER_ENDPOINT])
    """Endpoints to connect to [UAVORAN_ZENOH_CONNECT], e.g. ``tcp/127.0.0.1:7447``."""
    zenoh_listen: Endpoints = Field(default_factory=list)
    """Endpoints to listen on [UAVORAN_ZENOH_LISTEN]; empty: Zenoh's default for the mode
    (a peer on a free port, a client not at all)."""
    zenoh_user: str | None = None
    """User name for Zenoh's user/password authentication [UAVORAN_ZENOH_USER]."""
    zenoh_password: SecretStr | None = None
    """Password for Zenoh's user/password authentication [UAVORAN_ZENOH_PASSWORD]."""
    zenoh_auth_dictionary_file: Path | None = None
    """Router side: ``user:password`` lines accepted [UAVORAN_ZENOH_AUTH_DICTIONARY_FILE]."""
    zenoh_tls_root_ca: Path | None = None
    """CA certificate (PEM) the other side's TLS certificate must be signed by
    [UAVORAN_ZENOH_TLS_ROOT_CA]: a client checks the router's with it, a router under
    mutual TLS its clients'."""
    zenoh_tls_certificate: Path | None = None
    """This node's TLS certificate (PEM) [UAVORAN_ZENOH_TLS_CERTIFICATE]: a router's on its
    ``tls/`` listeners, a client's under mutual TLS."""
    zenoh_tls_private_key: Path | None = None
    """The private key (PEM) of that certificate [UAVORAN_ZENOH_TLS_PRIVATE_KEY]."""
    zenoh_tls_mutual: bool = False
    """Mutual TLS [UAVORAN_ZENOH_TLS_MUTUAL]: the router requires, and a client presents, a
    certificate signed by the root CA; set it on both sides."""
    zenoh_multicast_scouting: bool = False
    """Whether to discover peers by UDP multicast [UAVORAN_ZENOH_MULTICAST_SCOUTING]."""
    zenoh_config_file: Path | None = None
    """A Zenoh JSON5 configuration file the settings above are applied on top of
    [UAVORAN_ZENOH_CONFIG_FILE]."""

    data_dir: Path = Field(default_factory=default_data_dir)
    """Directory of the service's files [UAVORAN_DATA_DIR]: the default SQLite database."""
    database_url: str = ""
    """SQLAlchemy URL of the Shared Data Layer's database [UAVORAN_DATABASE_URL]; empty:
    ``sqlite:///{data_dir}/sdl.sqlite3``. PostgreSQL: ``postgresql+psycopg://user@host/db``."""

    sdl_host: str = "127.0.0.1"
    """Interface the SDL's REST API binds to [UAVORAN_SDL_HOST]."""
    sdl_port: int = Field(default=8002, ge=0, le=65535)
    """Port of the SDL's REST API [UAVORAN_SDL_PORT]; 0 picks a free port."""
    upload_max_bytes: int = Field(default=64 * 2**20, gt=0)
    """Largest upload payload the SDL accepts [bytes] [UAVORAN_UPLOAD_MAX_BYTES]."""
    telemetry_batch_size: int = Field(default=1000, gt=0)
    """Telemetry rows written per database transaction at most [UAVORAN_TELEMETRY_BATCH_SIZE]."""
    telemetry_flush_interval_s: float = Field(default=0.2, gt=0)
    """Longest a received telemetry sample waits before it is written [s]
    [UAVORAN_TELEMETRY_FLUSH_INTERVAL_S]."""

    rapp_host: str = "127.0.0.1"
    """Interface the Non-RT RIC rApp's REST API binds to [UAVORAN_RAPP_HOST]."""
    rapp_port: int = Field(default=8000, ge=0, le=65535)
    """Port of the rApp's REST API [UAVORAN_RAPP_PORT]; 0 picks a free port."""
    rapp_bootstrap: bool = True
    """Give an empty registry its root model when the rApp starts [UAVORAN_RAPP_BOOTSTRAP]."""
    rapp_bootstrap_root: Literal["base", "generalist"] = "base"
    """That root: ``base`` trained from scratch, or the shipped ``generalist`` registered
    [UAVORAN_RAPP_BOOTSTRAP_ROOT]."""
    rapp_bootstrap_episodes: int = Field(default=1200, gt=0)
    """Episode budget of a ``base`` root's training [UAVORAN_RAPP_BOOTSTRAP_EPISODES]."""

    api_token: SecretStr | None = None
    """Bearer token the rApp's mutating endpoints require [UAVORAN_API_TOKEN]; unset: the
    rApp generates one on its first start and keeps it in ``{data_dir}/api_token``."""

    xapp_host: str = "127.0.0.1"
    """Interface the Near-RT RIC xApp's REST API binds to [UAVORAN_XAPP_HOST]."""
    xapp_port: int = Field(default=8001, ge=0, le=65535)
    """Port of the xApp's REST API [UAVORAN_XAPP_PORT]; 0 picks a free port."""
    xapp_max_batch: int = Field(default=256, gt=0)
    """Most action requests the xApp answers with one forward pass [UAVORAN_XAPP_MAX_BATCH]."""

    uav_id: str = "uav-1"
    """Id of this UAV O-RU agent [UAVORAN_UAV_ID]: the ``{uav_id}`` of its keys; ``{hostname}``
    in it stands for this machine's host name (``uav-{hostname}`` in a container)."""
    uav_action_deadline_ms: int = Field(default=50, gt=0)
    """How long the UAV waits for the xApp's action before its local model decides [ms]
    [UAVORAN_UAV_ACTION_DEADLINE_MS]."""

    uav_step_interval_ms: int = Field(default=0, ge=0)
    """Wall time of one flight step [ms] [UAVORAN_UAV_STEP_INTERVAL_MS]: 0 flies as fast as
    the loop runs; 500 (dt = 0.5 s per 10 m step at 20 m/s) flies in real time."""

    @field_validator("zenoh_connect", "zenoh_listen", mode="before")
    @classmethod
    def _split_endpoints(cls, value: object) -> object:
        """Accept ``"a,b"`` and ``'["a", "b"]'`` as well as a list."""
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                return json.loads(text)
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @field_validator("uav_id")
    @classmethod
    def _expand_hostname(cls, value: str) -> str:
        """``{hostname}`` -> :func:`socket.gethostname`."""
        return value.replace(HOSTNAME, socket.gethostname())

    @model_validator(mode="after")
    def _defaults(self) -> Settings:
        """Router endpoint defaults; the default SQLite database in the data directory."""
        if self.zenoh_mode == "router":
            if "zenoh_connect" not in self.model_fields_set:
                self.zenoh_connect = []
            if "zenoh_listen" not in self.model_fields_set:
                self.zenoh_listen = [DEFAULT_ROUTER_ENDPOINT]
        if not self.database_url:
            self.database_url = f"sqlite:///{self.data_dir / 'sdl.sqlite3'}"
        return self

    @model_validator(mode="after")
    def _tls_pairs(self) -> Settings:
        """A TLS certificate comes with its key; mutual TLS needs both and the root CA."""
        if (self.zenoh_tls_certificate is None) != (self.zenoh_tls_private_key is None):
            raise ValueError(
                "zenoh_tls_certificate and zenoh_tls_private_key go together: set both or neither"
            )
        if self.zenoh_tls_mutual and (
            self.zenoh_tls_certificate is None or self.zenoh_tls_root_ca is None
        ):
            raise ValueError(
                "zenoh_tls_mutual needs zenoh_tls_certificate, zenoh_tls_private_key and "
                "zenoh_tls_root_ca"
            )
        return self
