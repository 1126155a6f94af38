"""The Non-RT RIC rApp service: Zenoh session, model registry client, training jobs (worker
processes), mission board, UAV feed, REST API (and dashboard) and the bootstrap training; a
scenario name it does not know is looked for among the SDL's registered scenarios.

The launcher drives a :class:`NonRtRic` (``start()`` / ``stop()``, or ``with``);
``python -m services.non_rt_ric`` runs :func:`main`.
"""

from __future__ import annotations

import logging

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
from services.runtime import Service, api_token, serve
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

    name, title = "rapp", "non-RT RIC rApp"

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
        self.registry: Registry | None = None
        self.trainings: TrainingJobs | None = None
        self.missions: MissionBoard | None = None
        self.uav_feed: UavFeed | None = None
        self.bootstrap: Bootstrap | None = None
        """The bootstrap decision, when ``settings.rapp_bootstrap`` is on."""

    def _start(self) -> None:
        """Open Zenoh, start the training dispatcher, subscribe, serve REST, decide on the
        bootstrap."""
        session = self.opened(open_session(self.settings), zenoh.Session.close)
        add_resolver(self.opened(SdlScenarios(session), remove_resolver))
        self.registry = Registry(session)
        jobs = TrainingJobs(
            self.registry,
            self._training_defaults,
            max_parallel=self._max_parallel,
            journal=Journal(self.settings.data_dir / TRAININGS_JOURNAL),
            ray_address=self.settings.ray_address,
        )
        self.trainings = self.opened(jobs, TrainingJobs.stop).start()
        self.missions = self.opened(
            MissionBoard(session, Journal(self.settings.data_dir / MISSIONS_JOURNAL)),
            MissionBoard.close,
        )
        self.uav_feed = UavFeed(session, on_caught_up=self.missions.track_telemetry)
        self.undeclare_on_stop([*self.missions.declare(), *self.uav_feed.declare()])
        if self._rest:
            token = api_token(self.settings, create=True)
            app = create_app(self.registry, self.trainings, self.missions, self.uav_feed, token)
            self.serve_rest(app, self.settings.rapp_host, self.settings.rapp_port)
        # open telemetry streams would keep the REST server from stopping: they end first
        self.on_stop(self.uav_feed.close)
        if self.settings.rapp_bootstrap:
            bootstrap = Bootstrap(
                self.registry,
                self.trainings,
                self.settings.rapp_bootstrap_episodes,
                root=self.settings.rapp_bootstrap_root,
            )
            self.bootstrap = self.opened(bootstrap, Bootstrap.stop).start()
        log.info(
            "non-RT RIC rApp up%s",
            f", REST on {self._server.url} (docs at /docs)" if self._server else "",
        )


def main() -> int:
    """``uavoran serve rapp``: the rApp with the settings of the environment until SIGINT or
    SIGTERM (logging level from UAVORAN_LOG_LEVEL, default INFO)."""
    return serve(NonRtRic(RappSettings()))
