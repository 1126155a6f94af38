"""The REST app, assembled: actions and health over the xApp's actions and Zenoh session."""

from __future__ import annotations

import zenoh
from fastapi import FastAPI

from services.api_docs import api_app
from services.near_rt_ric.api.routes import actions as action_routes
from services.near_rt_ric.api.routes import health as health_routes
from services.near_rt_ric.inference.actions import Actions


def create_app(actions: Actions, session: zenoh.Session) -> FastAPI:
    """The xApp's REST API, answering through ``actions`` (as the Zenoh queryable does)."""
    app = api_app(
        title="uav-oran Near-RT RIC xApp",
        description="Greedy UAV actions of the latest (or a named) model, hot-reloaded on "
        "registry events: the REST twin of the Zenoh queryable oran/v1/xapp/action.",
        version="1",
    )
    app.state.actions = actions
    app.state.zenoh = session
    for module in (action_routes, health_routes):
        app.include_router(module.router)
    return app
