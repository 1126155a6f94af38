"""The Non-RT RIC rApp service: Zenoh session, model registry client, training jobs (worker
processes), mission board, UAV feed, REST API (and dashboard) and the bootstrap training; a
scenario name it does not know is looked for among the SDL's registered scenarios.

The launcher drives a :class:`NonRtRic` (``start()`` / ``stop()``, or ``with``);
``python -m services.non_rt_ric`` runs :func:`main`.
"""

from __future__ import annotations

import logging
from typing import Any

import zenoh

from services.non_rt_ric.bus.missions import MissionBoard
from services.non_rt_ric.bus.registry import Registry
from services.non_rt_ric.bus.uavs import UavFeed
from services.non_rt_ric.core.config import TrainingDefaults
from services.non_rt_ric.core.journal import MISSIONS_JOURNAL, TRAININGS_JOURNAL, Journal
from services.non_rt_ric.main import create_app
from services.non_rt_ric.settings import RappSettings
from services.non_rt_ric.training.bootstrap import Bootstrap
from services.non_rt_ric.training.jobs import TrainingJobs
from services.runtime import RestServer, Service, api_token, serve
from uavoran.env.scenarios import add_resolver, remove_resolver
from uavoran.env.wire import SdlScenarios
from uavoran.wire.session import open_session

log = logging.getLogger(__name__)


class NonRtRic(Service):
    """The rApp: serves REST on ``settings.rapp_host:rapp_port`` and talks to the SDL and the
    UAVs over Zenoh; on an empty registry (``settings.rapp_bootstrap``) it trains ``base``
    for ``settings.rapp_bootstrap_episodes`` episodes.

    Args:
        settings: Zenoh session, REST host/port, bootstrap.
        rest: whether to serve the REST API (uvicorn on a thread).
        training_defaults: budgets of training jobs that leave them out (the bootstrap's
            included); default the library's.
        max_parallel_trainings: worker processes training at once.
    """

    def __init__(
        self,
        settings: RappSettings,
        *,
        rest: bool = True,
        training_defaults: TrainingDefaults | None = None,
        max_parallel_trainings: int = 1,
    ) -> None:
        self.settings = settings
        self._rest = rest
        self._training_defaults = training_defaults
        self._max_parallel = max_parallel_trainings
        self._zenoh: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._server: RestServer | None = None
        self._scenarios: SdlScenarios | None = None
        self.registry: Registry | None = None
        self.trainings: TrainingJobs | None = None
        self.missions: MissionBoard | None = None
        self.uav_feed: UavFeed | None = None
        self.bootstrap: Bootstrap | None = None
        """The bootstrap decision, when ``settings.rapp_bootstrap`` is on."""

    def _start(self) -> None:
        """Open Zenoh, start the training dispatcher, subscribe, serve REST, decide on the
        bootstrap."""
        self._zenoh = open_session(self.settings)
        self._scenarios = SdlScenarios(self._zenoh)
        add_resolver(self._scenarios)
        self.registry = Registry(self._zenoh)
        self.trainings = TrainingJobs(
            self.registry,
            self._training_defaults,
            max_parallel=self._max_parallel,
            journal=Journal(self.settings.data_dir / TRAININGS_JOURNAL),
            ray_address=self.settings.ray_address,
        ).start()
        self.missions = MissionBoard(
            self._zenoh, Journal(self.settings.data_dir / MISSIONS_JOURNAL)
        )
        self.uav_feed = UavFeed(self._zenoh)
        self._declared = [*self.missions.declare(), *self.uav_feed.declare()]
        if self._rest:
            token = api_token(self.settings, create=True)
            app = create_app(self.registry, self.trainings, self.missions, self.uav_feed, token)
            self._server = RestServer(
                app, self.settings.rapp_host, self.settings.rapp_port, "rapp-rest"
            )
            self._server.start()
        if self.settings.rapp_bootstrap:
            self.bootstrap = Bootstrap(
                self.registry,
                self.trainings,
                self.settings.rapp_bootstrap_episodes,
                root=self.settings.rapp_bootstrap_root,
            ).start()
        log.info(
            "non-RT RIC rApp up%s",
            f", REST on {self._server.url} (docs at /docs)" if self._server else "",
        )

    def stop(self) -> None:
        """Stop the bootstrap, end the telemetry streams, stop REST and subscriptions,
        terminate the training workers, close Zenoh."""
        if self.bootstrap is not None:
            self.bootstrap.stop()
        if self.uav_feed is not None:
            self.uav_feed.close()  # open streams would keep the REST server from stopping
        if self._server is not None:
            self._server.stop()
            self._server = None
        for entity in self._declared:
            entity.undeclare()
        self._declared = []
        if self.missions is not None:
            self.missions.close()
        if self.trainings is not None:
            self.trainings.stop()
            self.trainings = None
        if self._scenarios is not None:
            remove_resolver(self._scenarios)
            self._scenarios = None
        if self._zenoh is not None:
            self._zenoh.close()
            self._zenoh = None
        log.info("non-RT RIC rApp stopped")


def main() -> int:
    """``uavoran serve rapp``: the rApp with the settings of the environment until SIGINT or
    SIGTERM (logging level from UAVORAN_LOG_LEVEL, default INFO)."""
    return serve(NonRtRic(RappSettings()))
