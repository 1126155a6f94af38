"""The Shared Data Layer service: store + Zenoh queryables/subscribers + REST API.

The launcher runs :func:`main` (blocks until SIGINT/SIGTERM) or drives a
:class:`SharedDataLayer` itself (``start()`` / ``stop()``, or ``with``); ``python -m
services.shared_data_layer`` runs :func:`main`.
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor

import zenoh

from services.runtime import Service, serve
from services.shared_data_layer.bus.queryables import SdlQueryables
from services.shared_data_layer.bus.subscribers import (
    declare_published_records,
    declare_telemetry,
)
from services.shared_data_layer.core.db import make_engine, session_factory
from services.shared_data_layer.main import create_app
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.migrate import upgrade
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from uavoran.wire.session import open_session

log = logging.getLogger(__name__)


class SharedDataLayer(Service):
    """The SDL: migrates its database, then serves Zenoh and (optionally) REST.

    Args:
        settings: database URL, Zenoh session, REST host/port, upload limit, batching.
        rest: whether to serve the REST API with uvicorn on ``settings.sdl_port``.
        workers: threads serving queries and storing published records.
    """

    name, title = "sdl", "shared data layer"

    def __init__(self, settings: SdlSettings, *, rest: bool = True, workers: int = 4) -> None:
        self.settings = settings
        self._rest = rest
        self._workers = workers
        self.engine = make_engine(settings.database_url)
        self.sessions = session_factory(self.engine)
        self.telemetry = TelemetryWriter(
            self.sessions,
            batch_size=settings.telemetry_batch_size,
            flush_interval_s=settings.telemetry_flush_interval_s,
        )

    def _start(self) -> None:
        """Migrate the database, open Zenoh, declare the queryables and subscribers, serve
        REST."""
        self.on_stop(self.engine.dispose)
        revision = upgrade(self.engine)
        session = self.opened(open_session(self.settings), zenoh.Session.close)
        self.opened(self.telemetry, TelemetryWriter.stop).start()
        executor = self.opened(
            ThreadPoolExecutor(self._workers, thread_name_prefix="sdl-query"),
            lambda pool: pool.shutdown(wait=True),
        )
        queryables = SdlQueryables(
            self.sessions,
            session,
            executor,
            upload_max_bytes=self.settings.upload_max_bytes,
            telemetry=self.telemetry,
        )
        self.undeclare_on_stop(
            [
                *queryables.declare(),
                *declare_telemetry(session, self.telemetry),
                *declare_published_records(session, self.sessions, executor),
            ]
        )
        assert queryables.announcer is not None  # declared above
        queryables.announcer.start()
        if self._rest:
            app = create_app(self.sessions, self.telemetry.stats)
            self.serve_rest(app, self.settings.sdl_host, self.settings.sdl_port)
        log.info(
            "shared data layer up: %s at revision %s%s",
            self.engine.url.render_as_string(),
            revision,
            f", REST on http://{self.settings.sdl_host}:{self.rest_port}" if self._rest else "",
        )


def main() -> int:
    """``uavoran serve sdl``: the SDL with the settings of the environment until SIGINT or
    SIGTERM (logging level from UAVORAN_LOG_LEVEL, default INFO)."""
    return serve(SharedDataLayer(SdlSettings()))
