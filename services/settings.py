"""What the services' settings classes share beyond the Zenoh base
(:class:`~uavoran.wire.settings.ZenohSettings`): the data directory. Each service reads its
own settings class (``services/<service>/settings.py``), the launcher the union of them."""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field

from uavoran.wire.settings import ZenohSettings


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/uavoran``, that is ``~/.local/share/uavoran`` by default."""
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "uavoran"


class DataDirSettings(ZenohSettings):
    """The Zenoh settings and a data directory, for the services that keep files."""

    data_dir: Path = Field(default_factory=default_data_dir)
    """Directory of the service's files [UAVORAN_DATA_DIR]: the SDL's default SQLite
    database, the rApp's API token and training journal, the UAV agents' outboxes."""
