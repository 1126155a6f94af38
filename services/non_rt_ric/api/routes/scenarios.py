"""``/v1/scenarios``: the library's scenarios and pictures of their radio maps."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Response

from services.non_rt_ric.api.schemas.scenarios import ScenarioInfo, ScenarioList
from services.non_rt_ric.core import scenarios
from uavoran.errors import UserError

router = APIRouter(prefix="/v1/scenarios", tags=["scenarios"])


def _known(name: str) -> dict[str, Any]:
    try:
        return scenarios.describe(name)
    except UserError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


@router.get("")
def list_scenarios() -> ScenarioList:
    """Every scenario with its map size, altitude, O-RU sites, areas and S_max."""
    return ScenarioList(
        scenarios=[ScenarioInfo.model_validate(scenarios.describe(n)) for n in scenarios.names()]
    )


@router.get("/{name}")
def get_scenario(name: str) -> ScenarioInfo:
    """One scenario (404 naming the known ones if unknown)."""
    return ScenarioInfo.model_validate(_known(name))


@router.get(
    "/{name}/radiomap.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_radiomap_png(name: str) -> Response:
    """The outage map with the O-RU sites and the launch and target areas, as a PNG."""
    _known(name)
    return _png(scenarios.radiomap_png(name))


@router.get(
    "/{name}/outage.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_outage_png(name: str) -> Response:
    """The outage map alone, one pixel per cell, north up, no axes: a background to draw
    on in map coordinates (the scenario's ``extent_m``)."""
    _known(name)
    return _png(scenarios.outage_png(name))


def _png(content: bytes) -> Response:
    return Response(
        content=content, media_type="image/png", headers={"Cache-Control": "public, max-age=3600"}
    )
