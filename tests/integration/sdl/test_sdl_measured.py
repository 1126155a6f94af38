"""The measured layer: what flights measured in a scenario, per cell of its map's grid, over
Zenoh and REST; every stored sample counted once (a batch sent again adds nothing), samples
of other scenarios and of no measurement left out; its residuals against the map."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
import zenoh

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from tests.support import factories
from tests.support.databases import reachable
from tests.support.loopback import client_settings, wait_until
from uavoran.radio.fusion import RAYLEIGH_DB_MEAN, MeasuredLayer
from uavoran.radio.wire import radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import MeasuredLayer as MeasuredLayerMessage
from uavoran.wire.messages import TelemetryBatch
from uavoran.wire.query import request, upload
from uavoran.wire.session import open_session

Kind = keys.UploadKind
SAMPLES = [  # (step, x_m, y_m, measured_sinr_db): cells of 10 m
    (0, 5.0, 5.0, 2.0),
    (1, 7.0, 3.0, 4.0),  # the same cell (0, 0)
    (2, 25.0, 5.0, -1.0),  # cell (0, 2)
    (3, 15.0, 25.0, 8.0),  # cell (2, 1)
]


def _sample(step: int, x: float, y: float, measured: float, mission: str) -> object:
    t = factories.telemetry(step, mission_id=mission)
    t.x_m, t.y_m, t.measured_sinr_db, t.given_sinr_db = x, y, measured, 0.0
    return t


def test_the_measured_layer_counts_each_stored_sample_once(
    sdl_settings: SdlSettings, router_endpoint: str
) -> None:
    sdl = SharedDataLayer(sdl_settings.model_copy(update={"sdl_port": 0})).start()
    client = open_session(client_settings(router_endpoint))
    try:
        assert wait_until(lambda: reachable(client))
        city = factories.radio_map("measured-city", shape=(4, 5))
        upload(client, Kind.RADIOMAPS, radiomap_to_proto(city))
        for mission_id, scenario in (("m-here", "measured-city"), ("m-else", "env1")):
            mission = factories.mission(mission_id)
            mission.scenario = scenario
            codec.put(client, keys.uav_mission("uav-1"), mission)
        assert wait_until(lambda: _missions(sdl) == 2)
        here = TelemetryBatch(samples=[_sample(*s, "m-here") for s in SAMPLES])
        here.samples.append(factories.telemetry(4, mission_id="m-here"))  # measured nothing
        upload(client, Kind.TELEMETRY, here)
        upload(client, Kind.TELEMETRY, here)  # sent again: stored once, counted once
        upload(client, Kind.TELEMETRY, TelemetryBatch(samples=[_sample(0, 5, 5, 50, "m-else")]))

        layer = request(client, keys.sdl_measured("measured-city"), MeasuredLayerMessage)
        assert (layer.ny, layer.nx, layer.cell_size_m) == (4, 5, 10.0)
        assert list(layer.cells) == [0, 2, 11] and list(layer.count) == [2, 1, 1]
        assert list(layer.sum_db) == [6.0, -1.0, 8.0]
        assert list(layer.sum_sq_db2) == [20.0, 1.0, 64.0] and layer.samples == 4
        rest = httpx.get(f"http://127.0.0.1:{sdl.rest_port}/v1/scenarios/measured-city/measured")
        assert rest.status_code == 200
        assert rest.json()["cells"] == [0, 2, 11] and rest.json()["sum_db"] == [6.0, -1.0, 8.0]
        missing = httpx.get(f"http://127.0.0.1:{sdl.rest_port}/v1/scenarios/nowhere/measured")
        assert missing.status_code == 404

        residual = MeasuredLayer.of_measurements(
            city.sinr_db, layer.cells, layer.count, layer.sum_db, layer.sum_sq_db2
        )
        expected = [2.0, 4.0] - city.sinr_db[0, 0].astype(float) - RAYLEIGH_DB_MEAN
        assert residual.count[0, 0] == 2
        assert residual.sum_db[0, 0] == pytest.approx(expected.sum())
        assert residual.sum_sq_db2[0, 0] == pytest.approx((expected**2).sum())
        with pytest.raises(RemoteError, match="atlantis"):
            request(client, keys.sdl_measured("atlantis"), MeasuredLayerMessage)
    finally:
        client.close()
        sdl.stop()


def _missions(sdl: SharedDataLayer) -> int:
    from sqlalchemy import func, select

    from services.shared_data_layer.storage.tables import MissionRow

    with sdl.sessions() as session:
        return session.scalar(select(func.count()).select_from(MissionRow))


def test_no_measurement_yet_is_an_empty_layer(sdl: SharedDataLayer, client: zenoh.Session):
    layer = request(client, keys.sdl_measured("env2"), MeasuredLayerMessage)
    assert (layer.ny, layer.nx) == (201, 201) and layer.samples == 0 and not layer.cells
    assert np.isclose(layer.cell_size_m, 10.0)
