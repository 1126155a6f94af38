"""Registered scenarios in the SDL over real Zenoh, on each database: an acked, idempotent
upload that stores the map (as a RadioMap) with the definition, the scenario served with its
map and listed without it, and refusals (the library's checks, a name taken) that store
nothing."""

from __future__ import annotations

import pytest
import zenoh
from sqlalchemy import func, select

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.storage.tables import RadioMapRow, ScenarioRow
from tests.support import factories
from uavoran.env.wire import SdlScenarios
from uavoran.radio.wire import radiomap_from_proto, radiomap_to_proto
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import Error, RadioMap, Scenario
from uavoran.wire.query import request, request_all, upload

Kind = keys.UploadKind


def rows(sdl: SharedDataLayer) -> tuple[int, int]:
    """(scenario rows, radio map rows) stored."""
    with sdl.sessions() as session:
        scenarios = session.scalar(select(func.count()).select_from(ScenarioRow))
        maps = session.scalar(select(func.count()).select_from(RadioMapRow))
    return scenarios, maps


def test_a_scenario_is_stored_with_its_map_acked_and_idempotent(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    message = factories.scenario("ottawa")
    ack = upload(client, Kind.SCENARIOS, message)
    assert (ack.kind, ack.id, ack.duplicate) == ("scenarios", "ottawa", False)
    retry = upload(client, Kind.SCENARIOS, message)
    assert (retry.id, retry.sha256, retry.duplicate) == ("ottawa", ack.sha256, True)
    assert rows(sdl) == (1, 1)

    served = request(client, keys.sdl_scenario("ottawa"), Scenario)
    assert served == message  # definition and map, as uploaded
    radio_map = radiomap_from_proto(request(client, keys.sdl_radiomap("ottawa"), RadioMap))
    assert radio_map.name == "ottawa" and (radio_map.outage == factories.city_map().outage).all()
    listed = request_all(client, keys.sdl_scenario(keys.ANY), Scenario)
    assert [(s.name, s.max_steps, s.HasField("radio_map")) for s in listed] == [
        ("ottawa", 200, False)
    ]

    scenario, radio_map = SdlScenarios(client)("ottawa") or (None, None)
    assert scenario is not None and radio_map is not None
    assert (scenario.name, scenario.max_steps, scenario.launch_area.x_max_m) == ("ottawa", 200, 120)
    assert radio_map.shape == (40, 60) and radio_map.nofly.sum() == 100
    assert SdlScenarios(client)("atlantis") is None
    with pytest.raises(RemoteError) as caught:
        request(client, keys.sdl_scenario("atlantis"), Scenario)
    assert caught.value.code == Error.CODE_NOT_FOUND


def _broken(name: str, field: str) -> Scenario:
    message = factories.scenario(name)
    if field == "radio_map":
        message.ClearField("radio_map")
    elif field == "launch_area":  # all no-fly: inside the tower block
        tower = factories.CITY_TOWER
        message.launch_area.x_min_m, message.launch_area.x_max_m = tower["x_min_m"] + 5, 390.0
        message.launch_area.y_min_m, message.launch_area.y_max_m = tower["y_min_m"] + 5, 190.0
    elif field == "target_area":  # outside the 600 x 400 m map
        message.target_area.x_max_m = 900.0
    elif field == "max_steps":
        message.max_steps = 0
    elif field == "name":
        message.name = message.radio_map.name = "munich"
    return message


@pytest.mark.parametrize("field", ["radio_map", "launch_area", "target_area", "max_steps", "name"])
def test_a_scenario_the_checks_refuse_stores_nothing(
    sdl: SharedDataLayer, client: zenoh.Session, field: str
) -> None:
    with pytest.raises(RemoteError) as caught:
        upload(client, Kind.SCENARIOS, _broken("bad-city", field))
    assert caught.value.code == Error.CODE_INVALID_ARGUMENT
    assert f": {field}: " in caught.value.reason
    assert rows(sdl) == (0, 0)


def test_a_taken_name_is_refused_and_keeps_what_is_stored(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    upload(client, Kind.SCENARIOS, factories.scenario("rosslyn"))
    other = factories.scenario("rosslyn")
    other.max_steps = 300
    with pytest.raises(RemoteError) as caught:
        upload(client, Kind.SCENARIOS, other)
    assert caught.value.code == Error.CODE_ALREADY_EXISTS
    assert request(client, keys.sdl_scenario("rosslyn"), Scenario).max_steps == 200

    # a radio map stored on its own under the name, with other content
    stray = radiomap_to_proto(factories.radio_map("ottawa-2"))
    upload(client, Kind.RADIOMAPS, stray)
    with pytest.raises(RemoteError) as caught:
        upload(client, Kind.SCENARIOS, factories.scenario("ottawa-2"))
    assert caught.value.code == Error.CODE_ALREADY_EXISTS
    assert rows(sdl) == (1, 2)

    renamed = factories.scenario("quebec")
    renamed.radio_map.name = "montreal"
    with pytest.raises(RemoteError) as caught:
        upload(client, Kind.SCENARIOS, renamed)
    assert caught.value.code == Error.CODE_INVALID_ARGUMENT and "radio_map.name" in str(
        caught.value
    )
