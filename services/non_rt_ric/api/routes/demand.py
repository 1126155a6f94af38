"""``POST /v1/demand``: demand identification, users -> the UAV position p*."""

from __future__ import annotations

from fastapi import APIRouter

from services.non_rt_ric.api.schemas.common import points_xy_m
from services.non_rt_ric.api.schemas.scenarios import DemandAnswer, DemandRequest
from services.non_rt_ric.core import scenarios

router = APIRouter(prefix="/v1/demand", tags=["demand"])


@router.post("")
def identify(body: DemandRequest) -> DemandAnswer:
    """The candidate position serving the most users (ties: closest to them all); 422 if the
    scenario is unknown or a user lies outside its map."""
    scenario = scenarios.resolve(body.scenario)
    users = points_xy_m(body.users)
    return DemandAnswer.of(scenarios.identify(scenario, users, body.within, body.sinr_threshold_db))
