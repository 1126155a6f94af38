"""``GET /v1/uavs``: the UAV agents that are up (their liveliness tokens)."""

from __future__ import annotations

from fastapi import APIRouter

from services.non_rt_ric.api.deps import UavFeedDep
from services.non_rt_ric.api.schemas.uavs import UavList

router = APIRouter(prefix="/v1/uavs", tags=["uavs"])


@router.get("")
def list_uavs(feed: UavFeedDep) -> UavList:
    """Ids of the UAV agents whose liveliness token is up, sorted: where missions can go."""
    return UavList(uavs=feed.alive())
