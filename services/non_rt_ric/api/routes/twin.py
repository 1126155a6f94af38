"""``/v1/scenarios/{name}/twin``: the twin of a scenario, as the dashboard shows it: what
flights measured, the newest fused map, the gap of each mission flown, and pictures of the
prediction, the measured coverage and the fused map on one colour scale."""

from __future__ import annotations

import io
from typing import Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Response

from services.non_rt_ric.api.deps import MissionsDep, TwinDep
from services.non_rt_ric.api.schemas.twin import TwinMission, TwinView
from services.non_rt_ric.core import scenarios
from uavoran.errors import UserError
from uavoran.radio.wire import fused_map_from_proto

router = APIRouter(prefix="/v1/scenarios", tags=["twin"])

SINR_CMAP = "viridis"
"""Colour map of the SINR pictures (prediction and fused, on one scale)."""
COVERAGE_CMAP = "magma"
"""Colour map of the measured coverage (samples per cell, log scale)."""


def _scenario(name: str):
    try:
        return scenarios.resolve(name)
    except UserError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


@router.get("/{name}/twin")
def get_twin(name: str, twin: TwinDep, missions: MissionsDep) -> TwinView:
    """What flights measured in the scenario (from the SDL's measured layer), its newest
    fused map version, and every flown mission's gap with the map version it flew on."""
    _scenario(name)
    layer = twin.measured(name)
    newest = twin.version(name)
    flown = []
    for tracked in missions.list():
        result = tracked.result
        if (
            tracked.mission.scenario != name
            or result is None
            or not result.HasField("optimal_cost")
        ):
            continue
        if result.optimal_cost > 0:
            flown.append(
                TwinMission(
                    mission_id=result.mission_id,
                    map_version=result.map_version,
                    optimality_gap=result.cost / result.optimal_cost - 1.0,
                    reached=result.reached,
                    finished_unix_ms=result.finished_unix_ms,
                )
            )
    return TwinView(
        scenario=name,
        samples=layer.samples,
        cells_measured=len(layer.cells),
        map_version=newest.version if newest else 0,
        fused_samples=newest.samples if newest else 0,
        prior_db=newest.prior_db if newest else None,
        prior_corr_m=newest.prior_corr_m if newest else None,
        fused_unix_ms=newest.created_unix_ms if newest else None,
        missions=sorted(flown, key=lambda m: m.finished_unix_ms),
    )


@router.get(
    "/{name}/twin/{layer}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}, 404: {"description": "no fused map yet"}},
)
def get_twin_png(
    name: str, layer: Literal["prediction", "measured", "fused"], twin: TwinDep
) -> Response:
    """The prediction's SINR, the measured coverage (samples per cell, log scale) or the
    newest fused map's SINR, one pixel per cell, north up, no axes; the two SINR pictures
    share one scale (the prediction's 2nd to 98th percentile over the free cells)."""
    from matplotlib.image import imsave

    from uavoran.plots import field_image

    prediction = _scenario(name).radio_map()
    free = ~prediction.nofly
    low, high = np.percentile(prediction.sinr_db[free], [2, 98])
    limits = (float(low), float(high))
    if layer == "prediction":
        image = field_image(prediction.sinr_db, prediction.nofly, SINR_CMAP, limits)
    elif layer == "fused":
        newest = twin.version(name)
        if newest is None:
            raise HTTPException(404, f"no fused map of {name!r} yet: no mission has flown it")
        fused, _std_db = fused_map_from_proto(newest)
        image = field_image(fused.sinr_db, fused.nofly, SINR_CMAP, limits)
    else:
        measured = twin.measured(name)
        count = np.zeros(prediction.shape[0] * prediction.shape[1])
        count[np.asarray(measured.cells, np.int64)] = measured.count
        coverage = np.log1p(count.reshape(prediction.shape))
        top = max(float(coverage.max()), 1.0)
        image = field_image(coverage, prediction.nofly, COVERAGE_CMAP, (0.0, top))
    buffer = io.BytesIO()
    with scenarios.PLOTTING:
        imsave(buffer, image, format="png")
    return Response(
        content=buffer.getvalue(), media_type="image/png", headers={"Cache-Control": "no-store"}
    )
