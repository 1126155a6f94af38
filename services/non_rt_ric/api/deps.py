"""Dependencies injected into the routes (``RegistryDep``, ``TrainingsDep``, ``MissionsDep``,
``UavFeedDep``, ``TwinDep``) and the bearer-token guard of the mutating ones
(:data:`RequireToken`)."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from services.non_rt_ric.bus.missions import MissionBoard
from services.non_rt_ric.bus.registry import Registry
from services.non_rt_ric.bus.twin import TwinMaps
from services.non_rt_ric.bus.uavs import UavFeed
from services.non_rt_ric.training.jobs import TrainingJobs


def get_registry(request: Request) -> Registry:
    """The SDL's model registry."""
    return request.app.state.registry


def get_trainings(request: Request) -> TrainingJobs:
    """The training jobs."""
    return request.app.state.trainings


def get_missions(request: Request) -> MissionBoard:
    """The published missions."""
    return request.app.state.missions


def get_twin(request: Request) -> TwinMaps:
    """The scenarios' fused maps, over the registry's Zenoh session (made on first use)."""
    twin = getattr(request.app.state, "twin", None)
    if twin is None:
        twin = request.app.state.twin = TwinMaps(get_registry(request).session)
    return twin


def get_uav_feed(request: Request) -> UavFeed:
    """The UAVs that are up and their samples."""
    return request.app.state.uav_feed


_bearer = HTTPBearer(auto_error=False, description="the rApp's API token (`uavoran up` prints it)")


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 unless the request carries ``Authorization: Bearer <the rApp's API token>``."""
    expected: str = request.app.state.api_token
    if credentials is None or not secrets.compare_digest(
        credentials.credentials.encode(), expected.encode()
    ):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "a valid bearer token is required (Authorization: Bearer <token>; `uavoran up` "
            "prints it, the rApp keeps it in {data_dir}/api_token, UAVORAN_API_TOKEN sets it)",
            headers={"WWW-Authenticate": "Bearer"},
        )


RequireToken = [Depends(require_token)]
"""``dependencies=`` of every route that changes state (starts trainings, sends missions)."""

RegistryDep = Annotated[Registry, Depends(get_registry)]
TrainingsDep = Annotated[TrainingJobs, Depends(get_trainings)]
MissionsDep = Annotated[MissionBoard, Depends(get_missions)]
UavFeedDep = Annotated[UavFeed, Depends(get_uav_feed)]
TwinDep = Annotated[TwinMaps, Depends(get_twin)]
