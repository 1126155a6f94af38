"""The measured layer of a scenario: what flights measured there, per cell of its radio map's
grid (``oran/v1/sdl/measured/{scenario}`` and ``GET /v1/scenarios/{name}/measured``)."""

from __future__ import annotations

from sqlalchemy.orm import Session

from services.shared_data_layer.storage import reads
from uavoran.wire.messages import MeasuredLayer, RadioMap


def measured_layer(session: Session, scenario: str, radio_map: bytes) -> MeasuredLayer:
    """The MeasuredLayer of ``scenario`` on the grid of its stored ``radio_map`` (a
    serialised RadioMap message)."""
    grid = RadioMap.FromString(radio_map)
    shape = (int(grid.sinr_db.ny), int(grid.sinr_db.nx))
    origin = (grid.origin_x_m, grid.origin_y_m)
    cells, count, sum_db, sum_sq = reads.measured_cells(
        session, scenario, origin, grid.cell_size_m, shape
    )
    return MeasuredLayer(
        scenario=scenario,
        ny=shape[0],
        nx=shape[1],
        cell_size_m=grid.cell_size_m,
        origin_x_m=origin[0],
        origin_y_m=origin[1],
        cells=cells.tolist(),
        count=count.tolist(),
        sum_db=sum_db.tolist(),
        sum_sq_db2=sum_sq.tolist(),
        samples=int(count.sum()),
    )
