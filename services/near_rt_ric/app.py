"""The Near-RT RIC xApp service: greedy actions over Zenoh and REST, hot-reloaded models.

The launcher drives a :class:`NearRtRic` (``start()`` / ``stop()``, or ``with``);
``uavoran serve xapp`` and ``python -m services.near_rt_ric`` run :func:`main` (until
SIGINT/SIGTERM).
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor

import zenoh

from services.near_rt_ric.bus.queryables import ActionQueryable
from services.near_rt_ric.bus.subscribers import declare_registry_events
from services.near_rt_ric.inference.actions import Actions
from services.near_rt_ric.inference.batcher import Batcher
from services.near_rt_ric.inference.maps import ScenarioMaps
from services.near_rt_ric.inference.policies import PolicyStore
from services.near_rt_ric.main import create_app
from services.near_rt_ric.settings import XappSettings
from services.runtime import Service, serve
from uavoran.wire.session import open_session

log = logging.getLogger(__name__)


class NearRtRic(Service):
    """The xApp: answers ``oran/v1/xapp/action`` (and ``POST /v1/action``) with the greedy
    action of the latest model of the request's scenario, or of the model it names; models
    come from the Shared Data Layer and are swapped in on ``oran/v1/registry/events``.

    Args:
        settings: Zenoh session, REST host/port (``xapp_*``), largest batch.
        rest: whether to serve the REST API with uvicorn on ``settings.xapp_port``.
        fetch_timeout_s: how long a model download waits for the SDL [s].
        cache_size: models kept by id besides the latest of each scenario.
        fetch_workers: threads downloading models.
    """

    name, title = "xapp", "near-RT RIC xApp"

    def __init__(
        self,
        settings: XappSettings,
        *,
        rest: bool = True,
        fetch_timeout_s: float = 5.0,
        cache_size: int = 64,
        fetch_workers: int = 2,
    ) -> None:
        self.settings = settings
        self._rest = rest
        self._fetch_timeout_s = fetch_timeout_s
        self._cache_size = cache_size
        self._fetch_workers = fetch_workers
        self._actions: Actions | None = None

    @property
    def actions(self) -> Actions:
        """What both the queryable and the REST API answer through (its ``policies`` tell
        which models are loaded)."""
        if self._actions is None:
            raise RuntimeError("the xApp is not started")
        return self._actions

    def _start(self) -> None:
        """Open Zenoh, start the batcher, declare the queryable and the registry subscriber,
        serve REST."""
        session = self.opened(open_session(self.settings), zenoh.Session.close)
        executor = self.opened(
            ThreadPoolExecutor(self._fetch_workers, thread_name_prefix="xapp-fetch"),
            lambda pool: pool.shutdown(wait=True, cancel_futures=True),
        )
        policies = PolicyStore(
            session, executor, fetch_timeout_s=self._fetch_timeout_s, cache_size=self._cache_size
        )
        batcher = self.opened(Batcher(self.settings.xapp_max_batch), Batcher.stop)
        batcher.start()
        maps = self.opened(ScenarioMaps(session, executor), ScenarioMaps.close)
        self._actions = Actions(policies, batcher, maps)
        self.on_stop(setattr, self, "_actions", None)
        self.undeclare_on_stop(
            [
                ActionQueryable(self._actions).declare(session),
                *declare_registry_events(session, policies),
            ]
        )
        if self._rest:
            app = create_app(self._actions, session)
            self.serve_rest(app, self.settings.xapp_host, self.settings.xapp_port)
        log.info(
            "near-RT RIC xApp up: batches of up to %d%s",
            self.settings.xapp_max_batch,
            f", REST on http://{self.settings.xapp_host}:{self.rest_port}" if self._rest else "",
        )


def main() -> int:
    """``uavoran serve xapp``: the xApp with the settings of the environment until SIGINT
    or SIGTERM (logging level from UAVORAN_LOG_LEVEL, default INFO)."""
    return serve(NearRtRic(XappSettings()))
