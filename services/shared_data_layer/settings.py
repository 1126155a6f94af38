"""The Shared Data Layer's settings (environment variable in brackets): the Zenoh settings,
its data directory and database, its REST interface, the upload size limit and the
telemetry batching."""

from __future__ import annotations

from typing import Self

from pydantic import Field, PrivateAttr, model_validator

from services.settings import DataDirSettings


class SdlSettings(DataDirSettings):
    """What the SDL reads from ``UAVORAN_*`` variables (keyword arguments override them)."""

    database_url: str = ""
    """SQLAlchemy URL of the Shared Data Layer's database [UAVORAN_DATABASE_URL]; empty:
    ``sqlite:///{data_dir}/sdl.sqlite3``. PostgreSQL: ``postgresql+psycopg://user@host/db``."""
    _database_url_given: bool = PrivateAttr(default=True)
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

    @model_validator(mode="after")
    def _default_database(self) -> Self:
        """The default SQLite database in the data directory."""
        if not self.database_url:
            self.database_url = f"sqlite:///{self.data_dir / 'sdl.sqlite3'}"
            self._database_url_given = False
        return self

    @property
    def database_url_given(self) -> bool:
        """Whether the database was named (UAVORAN_DATABASE_URL or a keyword), not the default
        SQLite file of the data directory (which moves with ``data_dir``)."""
        return self._database_url_given
