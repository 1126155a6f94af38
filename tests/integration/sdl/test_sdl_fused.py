"""Fused map versions in the SDL: stored once per (scenario, version), acked again for the
same bytes, refused for other content under a taken version, for a version after a missing
one and for an invalid map; served newest or by version, on SQLite and PostgreSQL."""

from __future__ import annotations

import numpy as np
import pytest
import zenoh

from services.shared_data_layer.app import SharedDataLayer
from tests.support import factories
from uavoran.radio.wire import fused_map_from_proto, grid_to_proto
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import Error, FusedMap
from uavoran.wire.query import request, upload

Kind = keys.UploadKind


def test_versions_are_stored_once_in_order_and_served(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    first = upload(client, Kind.FUSED_MAPS, factories.fused_map())
    assert first.id == "tiny@1" and not first.duplicate
    assert upload(client, Kind.FUSED_MAPS, factories.fused_map()).duplicate  # a retry: acked again
    with pytest.raises(RemoteError) as taken:
        upload(client, Kind.FUSED_MAPS, factories.fused_map(shift_db=2.0))
    assert taken.value.code == Error.CODE_ALREADY_EXISTS
    with pytest.raises(RemoteError, match="version 2 is not stored"):
        upload(client, Kind.FUSED_MAPS, factories.fused_map(version=3))
    upload(client, Kind.FUSED_MAPS, factories.fused_map(version=2, shift_db=-1.0))

    newest = request(client, keys.sdl_fused("tiny"), FusedMap)
    assert newest.version == 2 and newest.samples == 20
    radio_map, std_db = fused_map_from_proto(newest)
    expected = factories.radio_map("tiny").sinr_db - 1.0
    np.testing.assert_allclose(radio_map.sinr_db, expected, rtol=1e-6)
    assert (std_db == 3.0).all()
    assert request(client, keys.sdl_fused("tiny", 1), FusedMap).samples == 10
    for selector, code in (
        (keys.sdl_fused("tiny", 9), Error.CODE_NOT_FOUND),
        (keys.sdl_fused("elsewhere"), Error.CODE_NOT_FOUND),
        (f"{keys.sdl_fused('tiny')}?version=two", Error.CODE_INVALID_ARGUMENT),
    ):
        with pytest.raises(RemoteError) as refused:
            request(client, selector, FusedMap)
        assert refused.value.code == code


@pytest.mark.parametrize(
    ("spoil", "reason"),
    [
        (lambda m: setattr(m, "version", 0), "version must be >= 1"),
        (lambda m: m.std_db.CopyFrom(grid_to_proto(-np.ones((3, 5)))), "std_db must be"),
        (lambda m: m.std_db.CopyFrom(grid_to_proto(np.ones((2, 2)))), "std_db must be"),
        (lambda m: setattr(m, "prior_db", float("nan")), "prior_db must be"),
        (lambda m: setattr(m.radio_map, "name", "other"), "is not the scenario's"),
    ],
)
def test_an_invalid_fused_map_is_refused_with_the_reason(
    sdl: SharedDataLayer, client: zenoh.Session, spoil, reason: str
) -> None:
    message = factories.fused_map("spoilt-city")
    spoil(message)
    with pytest.raises(RemoteError, match=reason) as refused:
        upload(client, Kind.FUSED_MAPS, message)
    assert refused.value.code == Error.CODE_INVALID_ARGUMENT
    with pytest.raises(RemoteError):
        request(client, keys.sdl_fused("spoilt-city"), FusedMap)
