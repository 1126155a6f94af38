"""The twin at the rApp, over real Zenoh and the SDL: a mission flies the prediction while
nothing is measured; once flights' measurements are stored, the next mission flies a new
fused map version (stored in the SDL, the prediction corrected where it was measured), a
mission with little new measured the same version (a new one once the measurements grew by
10 %), one asking for the prediction version 0;
``/v1/scenarios/{name}/twin`` and its pictures show it."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import zenoh

from services.shared_data_layer.storage import reads
from tests.support import factories
from tests.support.loopback import wait_until
from tests.support.rapp import Stack, running_stack, stub_model
from uavoran.env.scenarios import get_scenario
from uavoran.radio.wire import fused_map_from_proto
from uavoran.wire import keys
from uavoran.wire.codec import put
from uavoran.wire.messages import FusedMap, TelemetryBatch
from uavoran.wire.query import request, upload

SCENARIO = "env2"
MEASURED_DB = 40.0
"""What the fake flight measured everywhere it flew: far above the prediction."""


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    def register_base(client: zenoh.Session) -> None:
        upload(client, keys.UploadKind.MODELS, stub_model("base-stub-1"))

    with running_stack(tmp_path_factory.mktemp("twin"), before_rapp=register_base) as running:
        yield running


def post(stack: Stack, **body: object) -> dict:
    answer = stack.http.post("/v1/missions", json={"uav_id": "uav-1", "scenario": SCENARIO, **body})
    assert answer.status_code == 202, answer.text
    return answer.json()


def measure_along(stack: Stack, mission_id: str, cells: list[tuple[int, int]]) -> None:
    """Store telemetry of ``mission_id`` measuring :data:`MEASURED_DB` at ``cells``."""
    assert wait_until(lambda: stored(stack, mission_id))
    radio_map = get_scenario(SCENARIO).radio_map()
    batch = TelemetryBatch()
    for step, (iy, ix) in enumerate(cells):
        sample = factories.telemetry(step, mission_id=mission_id)
        x0, y0 = radio_map.origin_m
        sample.x_m = x0 + (ix + 0.5) * radio_map.cell_size_m
        sample.y_m = y0 + (iy + 0.5) * radio_map.cell_size_m
        sample.measured_sinr_db, sample.given_sinr_db = MEASURED_DB, 0.0
        batch.samples.append(sample)
    upload(stack.zenoh, keys.UploadKind.TELEMETRY, batch)


def stored(stack: Stack, mission_id: str) -> bool:
    with stack.sdl.sessions() as session:
        return reads.mission(session, mission_id) is not None


def test_missions_fly_the_newest_fused_map_and_the_twin_shows_it(stack: Stack) -> None:
    assert stack.http.get(f"/v1/scenarios/{SCENARIO}/twin/fused.png").status_code == 404
    first = post(stack)
    assert first["map_version"] == 0  # nothing measured yet: the prediction
    flown = [(100, ix) for ix in range(60, 90)]
    measure_along(stack, first["mission_id"], flown)

    second = post(stack)
    assert second["map_version"] == 1
    view = stack.http.get(f"/v1/missions/{second['mission_id']}").json()
    assert view["map_version"] == 1
    fused = request(stack.zenoh, keys.sdl_fused(SCENARIO, 1), FusedMap)
    assert fused.samples == len(flown) and fused.cells_observed == len(flown)
    radio_map, std_db = fused_map_from_proto(fused)
    prediction = get_scenario(SCENARIO).radio_map()
    raised = radio_map.sinr_db - prediction.sinr_db
    assert raised[100, 60:90].min() > 5.0  # pulled toward what was measured there
    assert abs(raised[10, 10]) < 0.1 and std_db[10, 10] == pytest.approx(6.0)  # far: the prior
    assert std_db[100, 75] < 4.0  # one faded sample per cell, 30 cells in a row
    assert np.array_equal(radio_map.nofly, prediction.nofly)

    third = post(stack)
    assert third["map_version"] == 1  # nothing new measured: the same version
    measure_along(stack, third["mission_id"], [(50, 50), (50, 51)])
    fourth = post(stack)
    assert fourth["map_version"] == 1  # 32 samples: not 10 % more than v1's 30
    measure_along(stack, fourth["mission_id"], [(60, 50)])
    assert post(stack)["map_version"] == 2  # 33: a new version
    assert post(stack, map="prediction")["map_version"] == 0
    assert (
        stack.http.post(
            "/v1/missions", json={"uav_id": "uav-1", "scenario": SCENARIO, "map": "truth"}
        ).status_code
        == 422
    )

    result = factories.mission_result(second["mission_id"])
    result.scenario, result.map_version, result.cost, result.optimal_cost = SCENARIO, 1, 12.0, 10.0
    put(stack.zenoh, keys.uav_mission_result("uav-1"), result)
    twin = {}

    def shown() -> bool:
        twin.update(stack.http.get(f"/v1/scenarios/{SCENARIO}/twin").json())
        return bool(twin["missions"])

    assert wait_until(shown)
    assert twin["map_version"] == 2 and twin["samples"] == twin["fused_samples"] == 33
    assert twin["cells_measured"] == 33 and twin["prior_db"] == 6.0
    (mission,) = twin["missions"]
    assert mission["map_version"] == 1 and mission["optimality_gap"] == pytest.approx(0.2)
    for layer in ("prediction", "measured", "fused"):
        picture = stack.http.get(f"/v1/scenarios/{SCENARIO}/twin/{layer}.png")
        assert picture.status_code == 200 and picture.content.startswith(b"\x89PNG")
    assert stack.http.get(f"/v1/scenarios/{SCENARIO}/twin/truth.png").status_code == 422
    assert stack.http.get("/v1/scenarios/atlantis/twin").status_code == 404
