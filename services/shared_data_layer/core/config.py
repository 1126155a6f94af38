"""The SDL's settings: the system's :class:`~uavoran.wire.settings.Settings`.

The SDL reads (environment variable in brackets) the Zenoh settings, its database
[UAVORAN_DATABASE_URL] (default ``sqlite:///{data_dir}/sdl.sqlite3``), its data directory
[UAVORAN_DATA_DIR], its REST port [UAVORAN_SDL_PORT, 8002], the upload size limit
[UAVORAN_UPLOAD_MAX_BYTES] and the telemetry batching [UAVORAN_TELEMETRY_*].
"""

from __future__ import annotations

from functools import cache

from uavoran.wire.settings import Settings

__all__ = ["Settings", "get_settings"]


@cache
def get_settings() -> Settings:
    """The settings read once from the environment."""
    return Settings()
