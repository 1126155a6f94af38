"""Dependencies injected into the routes (``RegistryDep``, ``TrainingsDep``, ``MissionsDep``,
``UavFeedDep``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from services.non_rt_ric.bus.missions import MissionBoard
from services.non_rt_ric.bus.registry import Registry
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


def get_uav_feed(request: Request) -> UavFeed:
    """The UAVs that are up and their samples."""
    return request.app.state.uav_feed


RegistryDep = Annotated[Registry, Depends(get_registry)]
TrainingsDep = Annotated[TrainingJobs, Depends(get_trainings)]
MissionsDep = Annotated[MissionBoard, Depends(get_missions)]
UavFeedDep = Annotated[UavFeed, Depends(get_uav_feed)]
