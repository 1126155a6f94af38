"""The REST app, assembled: one router per resource over one database."""

from __future__ import annotations

from fastapi import FastAPI
from sqlalchemy.orm import Session, sessionmaker

from services.api_docs import api_app
from services.shared_data_layer.api.routes import health, missions, models, scenarios, trainings
from services.shared_data_layer.storage.telemetry import TelemetryStats


def create_app(sessions: sessionmaker[Session], telemetry: TelemetryStats | None = None) -> FastAPI:
    """The SDL's read-only REST API over the database of ``sessions``; ``telemetry``: the
    telemetry writer's counters, shown on ``/health``."""
    app = api_app(
        title="uav-oran Shared Data Layer",
        description=(
            "Read-only view of the SDL's store: models, training runs, missions, and what "
            "flights measured in each scenario."
        ),
        version="1",
    )
    app.state.sessions = sessions
    app.state.telemetry = telemetry
    for module in (health, models, trainings, missions, scenarios):
        app.include_router(module.router)
    return app
