"""The Shared Data Layer service: store + Zenoh queryables/subscribers + REST API.

The launcher runs :func:`main` (blocks until SIGINT/SIGTERM) or drives a
:class:`SharedDataLayer` itself (``start()`` / ``stop()``, or ``with``); ``python -m
services.shared_data_layer`` runs :func:`main`.
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import zenoh

from services.runtime import RestServer, Service, serve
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

    def __init__(self, settings: SdlSettings, *, rest: bool = True, workers: int = 4) -> None:
        self.settings = settings
        self._rest = rest
        self._workers = workers
        self._declared: list[Any] = []
        self._zenoh: zenoh.Session | None = None
        self._server: RestServer | None = None
        self.engine = make_engine(settings.database_url)
        self.sessions = session_factory(self.engine)
        self.telemetry = TelemetryWriter(
            self.sessions,
            batch_size=settings.telemetry_batch_size,
            flush_interval_s=settings.telemetry_flush_interval_s,
        )
        self._executor: ThreadPoolExecutor | None = None

    def _start(self) -> None:
        """Migrate the database, open Zenoh, declare the queryables and subscribers, serve
        REST."""
        revision = upgrade(self.engine)
        self._executor = ThreadPoolExecutor(self._workers, thread_name_prefix="sdl-query")
        self._zenoh = open_session(self.settings)
        self.telemetry.start()
        queryables = SdlQueryables(
            self.sessions,
            self._zenoh,
            self._executor,
            upload_max_bytes=self.settings.upload_max_bytes,
        )
        self._declared = [
            *queryables.declare(),
            *declare_telemetry(self._zenoh, self.telemetry),
            *declare_published_records(self._zenoh, self.sessions, self._executor),
        ]
        if self._rest:
            self._serve_rest()
        log.info(
            "shared data layer up: %s at revision %s%s",
            self.engine.url.render_as_string(),
            revision,
            f", REST on http://{self.settings.sdl_host}:{self.rest_port}" if self._rest else "",
        )

    def _serve_rest(self) -> None:
        app = create_app(self.sessions, self.telemetry.stats)
        self._server = RestServer(app, self.settings.sdl_host, self.settings.sdl_port, "sdl-rest")
        self._server.start()

    def stop(self) -> None:
        """Stop serving, write the queued telemetry, close Zenoh and the database."""
        for entity in self._declared:
            entity.undeclare()
        self._declared = []
        if self._server is not None:
            self._server.stop()
            self._server = None
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
        self.telemetry.stop()
        if self._zenoh is not None:
            self._zenoh.close()
            self._zenoh = None
        self.engine.dispose()
        log.info("shared data layer stopped")


def main() -> int:
    """``uavoran serve sdl``: the SDL with the settings of the environment until SIGINT or
    SIGTERM (logging level from UAVORAN_LOG_LEVEL, default INFO)."""
    return serve(SharedDataLayer(SdlSettings()))
