""":class:`~uavoran.radio.radiomap.RadioMap` <-> ``uavoran.v1.RadioMap``; the twin's
measured layer and fused maps off the wire.

Arrays travel as packed little-endian float32 bytes with their shape (``Float32Grid``), so a
201 x 201 map is 3 x 162 KB on the wire, readable by ``numpy.frombuffer(data, "<f4")``.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

from uavoran.errors import UserError
from uavoran.radio.radiomap import RadioMap
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Float32Grid
from uavoran.wire.messages import FusedMap as FusedMapMessage
from uavoran.wire.messages import MeasuredLayer as MeasuredLayerMessage
from uavoran.wire.messages import RadioMap as RadioMapMessage

if TYPE_CHECKING:
    from uavoran.radio.fusion import MeasuredLayer


def grid_to_proto(array: np.ndarray) -> Float32Grid:
    """A 2-D array as a ``Float32Grid`` (converted to float32)."""
    a = np.ascontiguousarray(array, dtype="<f4")
    if a.ndim != 2:
        raise WireError(f"a Float32Grid is 2-D, got shape {a.shape}")
    return Float32Grid(ny=a.shape[0], nx=a.shape[1], data=a.tobytes())


def grid_from_proto(grid: Float32Grid, what: str = "grid") -> np.ndarray:
    """The ``(ny, nx)`` float32 array of a ``Float32Grid``; WireError if sizes disagree."""
    expected = 4 * grid.ny * grid.nx
    if len(grid.data) != expected:
        raise WireError(
            f"{what}: {len(grid.data)} bytes for a {grid.ny} x {grid.nx} float32 grid "
            f"(expected {expected})"
        )
    return np.frombuffer(grid.data, dtype="<f4").reshape(grid.ny, grid.nx).astype(np.float32)


def radiomap_to_proto(radio_map: RadioMap) -> RadioMapMessage:
    """The wire message of ``radio_map`` (all fields, meta as a JSON object)."""
    message = RadioMapMessage(
        name=radio_map.name,
        cell_size_m=radio_map.cell_size_m,
        origin_x_m=radio_map.origin_m[0],
        origin_y_m=radio_map.origin_m[1],
        altitude_m=radio_map.altitude_m,
        sinr_db=grid_to_proto(radio_map.sinr_db),
        outage=grid_to_proto(radio_map.outage),
        meta_json=json.dumps(radio_map.meta, sort_keys=True),
    )
    if radio_map.building_height_m is not None:
        message.building_height_m.CopyFrom(grid_to_proto(radio_map.building_height_m))
    return message


def radiomap_from_proto(message: RadioMapMessage) -> RadioMap:
    """The :class:`RadioMap` of a wire message; WireError if it is not a valid map."""
    try:
        meta = json.loads(message.meta_json) if message.meta_json else {}
        heights = (
            grid_from_proto(message.building_height_m, "building_height_m")
            if message.HasField("building_height_m")
            else None
        )
        return RadioMap(
            sinr_db=grid_from_proto(message.sinr_db, "sinr_db"),
            outage=grid_from_proto(message.outage, "outage"),
            cell_size_m=message.cell_size_m,
            origin_m=(message.origin_x_m, message.origin_y_m),
            altitude_m=message.altitude_m,
            name=message.name,
            meta=meta,
            building_height_m=heights,
        )
    except (UserError, json.JSONDecodeError) as exc:
        raise WireError(f"invalid RadioMap {message.name!r}: {exc}") from exc


def measured_layer_of(message: MeasuredLayerMessage, prediction: RadioMap) -> MeasuredLayer:
    """The residual layer (:class:`~uavoran.radio.fusion.MeasuredLayer`) of the SDL's
    MeasuredLayer of a scenario against its prediction, the map the measurements are
    compared with; WireError if the layer is not on the prediction's grid."""
    from uavoran.radio.fusion import MeasuredLayer

    if (message.ny, message.nx) != prediction.shape:
        raise WireError(
            f"the measured layer's {message.ny} x {message.nx} grid is not the map's "
            f"{prediction.shape[0]} x {prediction.shape[1]}"
        )
    try:
        return MeasuredLayer.of_measurements(
            prediction.sinr_db,
            np.asarray(message.cells, np.int64),
            np.asarray(message.count, np.int64),
            np.asarray(message.sum_db),
            np.asarray(message.sum_sq_db2),
        )
    except ValueError as exc:
        raise WireError(f"measured layer of {message.scenario!r}: {exc}") from None


def fused_map_from_proto(message: FusedMapMessage) -> tuple[RadioMap, np.ndarray]:
    """The fused map of a FusedMap message and its standard deviation [dB] per cell;
    WireError if it is not a valid map."""
    radio_map = radiomap_from_proto(message.radio_map)
    std_db = grid_from_proto(message.std_db, "std_db")
    if std_db.shape != radio_map.shape:
        raise WireError(f"std_db's grid {std_db.shape} is not the map's {radio_map.shape}")
    return radio_map, std_db
