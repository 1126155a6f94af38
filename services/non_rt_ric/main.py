"""The REST app, assembled: one router per resource over the rApp's registry client,
training jobs, mission board and UAV feed, and the dashboard at ``/``."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError

from services.api_docs import api_app
from services.non_rt_ric.api import responses
from services.non_rt_ric.api.routes import (
    dashboard,
    demand,
    health,
    missions,
    models,
    scenarios,
    telemetry,
    trainings,
    twin,
    uavs,
)
from services.non_rt_ric.bus.missions import MissionBoard
from services.non_rt_ric.bus.registry import Registry
from services.non_rt_ric.bus.uavs import UavFeed
from services.non_rt_ric.training.jobs import TrainingJobs
from uavoran.errors import UserError
from uavoran.wire.errors import RemoteError, ReplyTimeout


def create_app(
    registry: Registry,
    training_jobs: TrainingJobs,
    mission_board: MissionBoard,
    uav_feed: UavFeed,
    api_token: str,
) -> FastAPI:
    """The rApp's REST API; the mutating endpoints require ``api_token`` as a bearer token.
    An SDL that does not answer is a 503, one that refuses a 502."""
    app = api_app(
        title="uav-oran Non-RT RIC rApp",
        description="Trainings and transfer chains, the model registry, demand "
        "identification and missions.",
        version="1",
        default_response_class=responses.FiniteJSONResponse,
    )
    app.state.registry = registry
    app.state.trainings = training_jobs
    app.state.missions = mission_board
    app.state.uav_feed = uav_feed
    app.state.api_token = api_token
    app.add_exception_handler(RequestValidationError, responses.invalid_request)
    app.add_exception_handler(UserError, responses.refused)
    app.add_exception_handler(ReplyTimeout, responses.sdl_silent)
    app.add_exception_handler(RemoteError, responses.sdl_refused)
    for module in (health, scenarios, twin, demand, trainings, models, missions, uavs, telemetry):
        app.include_router(module.router)
    app.include_router(dashboard.router)
    app.mount(dashboard.STATIC_PATH, dashboard.static_files(), name="static")
    return app
