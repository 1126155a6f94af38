"""``/v1/scenarios``: what flights measured in a scenario."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from services.shared_data_layer.api.deps import Id, SessionDep
from services.shared_data_layer.api.schemas import MeasuredLayerView
from services.shared_data_layer.storage import reads
from services.shared_data_layer.storage.measured import measured_layer

router = APIRouter(prefix="/v1/scenarios", tags=["scenarios"])


@router.get("/{name}/measured")
def get_measured(session: SessionDep, name: Id) -> MeasuredLayerView:
    """The SINR flights measured in the scenario, per cell of its radio map's grid (cells
    row-major, ``iy * nx + ix``); 404 before its map is stored (a UAV's first mission there
    stores it)."""
    stored = reads.radio_map(session, name)
    if stored is None:
        raise HTTPException(status_code=404, detail=f"no radio map of {name!r} is stored")
    layer = measured_layer(session, name, stored.message)
    return MeasuredLayerView(
        scenario=name,
        shape=[layer.ny, layer.nx],
        cell_size_m=layer.cell_size_m,
        origin_m=[layer.origin_x_m, layer.origin_y_m],
        samples=layer.samples,
        cells=list(layer.cells),
        count=list(layer.count),
        sum_db=list(layer.sum_db),
        sum_sq_db2=list(layer.sum_sq_db2),
    )
