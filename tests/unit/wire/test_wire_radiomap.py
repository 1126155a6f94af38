"""RadioMap <-> uavoran.v1.RadioMap: exact float32 round trip, shapes checked."""

import numpy as np
import pytest

from uavoran.radio.radiomap import RadioMap
from uavoran.radio.wire import grid_from_proto, radiomap_from_proto, radiomap_to_proto
from uavoran.wire import codec
from uavoran.wire.errors import WireError
from uavoran.wire.messages import RadioMap as RadioMapMessage


def _map(heights: bool) -> RadioMap:
    rng = np.random.default_rng(0)
    return RadioMap(
        sinr_db=rng.normal(0, 10, (3, 5)),
        outage=rng.uniform(0, 1, (3, 5)),
        cell_size_m=10.0,
        origin_m=(-20.0, 5.0),
        altitude_m=120.0,
        name="tiny",
        meta={"source": "test", "frequency_hz": 2e9},
        building_height_m=rng.uniform(0, 150, (3, 5)) if heights else None,
    )


@pytest.mark.parametrize("heights", [True, False])
def test_round_trip_is_exact(heights: bool) -> None:
    original = _map(heights)
    data, encoding = codec.encode(radiomap_to_proto(original))
    back = radiomap_from_proto(codec.decode(RadioMapMessage, data, encoding))
    np.testing.assert_array_equal(back.sinr_db, original.sinr_db)
    np.testing.assert_array_equal(back.outage, original.outage)
    assert (back.cell_size_m, back.origin_m, back.altitude_m, back.name, back.meta) == (
        10.0,
        (-20.0, 5.0),
        120.0,
        "tiny",
        original.meta,
    )
    if heights:
        np.testing.assert_array_equal(back.building_height_m, original.building_height_m)
    else:
        assert back.building_height_m is None


def test_arrays_are_packed_little_endian_float32_row_major() -> None:
    message = radiomap_to_proto(_map(False))
    assert (message.outage.ny, message.outage.nx) == (3, 5)
    flat = np.frombuffer(message.outage.data, dtype="<f4")
    np.testing.assert_array_equal(flat.reshape(3, 5), _map(False).outage)


def test_inconsistent_messages_are_refused() -> None:
    message = radiomap_to_proto(_map(False))
    message.outage.data = message.outage.data[:-4]
    with pytest.raises(WireError, match="outage: 56 bytes for a 3 x 5 float32 grid"):
        radiomap_from_proto(message)
    bad = radiomap_to_proto(_map(False))
    bad.cell_size_m = 0.0
    with pytest.raises(WireError, match=r"invalid RadioMap 'tiny'.*cell_size_m"):
        radiomap_from_proto(bad)
    with pytest.raises(WireError, match="expected 60"):
        grid_from_proto(type(message.outage)(ny=3, nx=5, data=b"\0" * 4))
