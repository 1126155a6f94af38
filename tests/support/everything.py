"""Every service in-process, for the bad-input tests (OpenAPI fuzzing, the garbage sweep,
path traversal): a Zenoh router on loopback, the SDL (REST on, SQLite), the xApp (REST on),
the rApp (REST on, bearer token, no training ever starts) and, optionally, one UAV agent;
the store is seeded so every read endpoint has something to answer."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from services.launcher import SystemSettings
from services.near_rt_ric.app import NearRtRic
from services.non_rt_ric.app import NonRtRic
from services.runtime import api_token
from services.shared_data_layer.app import SharedDataLayer
from services.uav_oru.app import UavAgent
from tests.support import factories
from tests.support.databases import fresh_database, reachable
from tests.support.loopback import client_settings, wait_until, zenoh_router
from tests.support.models import saved_model
from tests.support.rapp import TINY
from tests.support.xapp import xapp_answers
from uavoran.model.wire import model_artifact
from uavoran.radio.wire import radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.query import upload
from uavoran.wire.session import open_session

Kind = keys.UploadKind

SEEDED_STEPS = 20
"""Telemetry samples of the seeded mission."""


@dataclass
class Seeded:
    """Ids of what :func:`seed_store` stored."""

    base_model_id: str
    env1_model_id: str
    run_id: str = "run-1"
    mission_id: str = "mission-1"
    uav_id: str = "uav-1"
    radio_map: str = "tiny"


@dataclass
class Everything:
    """The running services, a Zenoh client of their router, and the rApp's token."""

    settings: SystemSettings
    sdl: SharedDataLayer
    xapp: NearRtRic
    rapp: NonRtRic
    uav: UavAgent | None
    zenoh: zenoh.Session
    token: str
    seeded: Seeded

    @property
    def sdl_url(self) -> str:
        """Base URL of the SDL's REST API."""
        return f"http://127.0.0.1:{self.sdl.rest_port}"

    @property
    def xapp_url(self) -> str:
        """Base URL of the xApp's REST API."""
        return f"http://127.0.0.1:{self.xapp.rest_port}"

    @property
    def rapp_url(self) -> str:
        """Base URL of the rApp's REST API."""
        return f"http://127.0.0.1:{self.rapp.rest_port}"


def seed_store(session: zenoh.Session) -> Seeded:
    """Upload (acked) a usable base model and an env1 child, a training run, a mission with
    its result and telemetry, a radio map and a fused map of it."""
    base = saved_model(seed=1)
    child = saved_model(seed=2, scenario="env1")
    child.parent = base.model_id
    seeded = Seeded(base.model_id, child.model_id)
    upload(session, Kind.MODELS, model_artifact(base, created_unix_ms=1_000))
    upload(session, Kind.MODELS, model_artifact(child, created_unix_ms=2_000))
    upload(session, Kind.TRAININGS, factories.training(model_id=child.model_id))
    upload(session, Kind.MISSIONS, factories.mission())
    upload(session, Kind.MISSION_RESULTS, factories.mission_result())
    upload(session, Kind.RADIOMAPS, radiomap_to_proto(factories.radio_map(seeded.radio_map)))
    upload(session, Kind.FUSED_MAPS, factories.fused_map(seeded.radio_map))
    for step in range(SEEDED_STEPS):
        codec.put(
            session,
            keys.uav_telemetry(seeded.uav_id),
            factories.telemetry(step),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
    return seeded


@dataclass
class RunningSdl:
    """A router's endpoint, an SDL (REST on) on it with a seeded store, a client session."""

    settings: SystemSettings
    sdl: SharedDataLayer
    zenoh: zenoh.Session
    seeded: Seeded

    @property
    def url(self) -> str:
        """Base URL of the SDL's REST API."""
        return f"http://127.0.0.1:{self.sdl.rest_port}"


@contextmanager
def running_sdl(
    tmp_path: Path, *, backend: str = "sqlite", **overrides: Any
) -> Iterator[RunningSdl]:
    """A router of its own and the SDL on a fresh database of ``backend`` (``sqlite`` in
    ``tmp_path``, or ``postgresql``), seeded (:func:`seed_store`); ``overrides``: settings
    fields shared with the services started beside it."""
    with ExitStack() as stack:
        _router, endpoint = stack.enter_context(zenoh_router())
        settings = client_settings(
            endpoint,
            SystemSettings,
            database_url=stack.enter_context(fresh_database(backend, tmp_path)),
            data_dir=tmp_path,
            sdl_port=0,
            telemetry_flush_interval_s=0.05,
            **overrides,
        )
        sdl = stack.enter_context(SharedDataLayer(settings))
        client = stack.enter_context(open_session(client_settings(endpoint)))
        assert wait_until(lambda: reachable(client)), "the SDL never answered"
        seeded = seed_store(client)
        assert wait_until(lambda: sdl.telemetry.stats.written == SEEDED_STEPS)
        yield RunningSdl(settings, sdl, client, seeded)


@contextmanager
def running_everything(tmp_path: Path, *, uav_id: str | None = None) -> Iterator[Everything]:
    """Start everything on its own router with a seeded store (SQLite); with ``uav_id``, a
    UAV agent too. The rApp runs no training worker (``max_parallel_trainings=0``): a job it
    accepts stays queued, so fuzzing ``POST /v1/trainings`` costs no CPU."""
    with ExitStack() as stack:
        base = stack.enter_context(
            running_sdl(
                tmp_path,
                xapp_port=0,
                rapp_port=0,
                rapp_bootstrap=False,
                uav_id=uav_id or "uav-1",
            )
        )
        settings, client = base.settings, base.zenoh
        xapp = stack.enter_context(NearRtRic(settings))
        assert wait_until(lambda: xapp_answers(client)), "the xApp never answered"
        rapp = stack.enter_context(
            NonRtRic(settings, training_defaults=TINY, max_parallel_trainings=0)
        )
        uav = stack.enter_context(UavAgent(settings)) if uav_id else None
        token = api_token(settings)
        assert token is not None
        yield Everything(settings, base.sdl, xapp, rapp, uav, client, token, base.seeded)
