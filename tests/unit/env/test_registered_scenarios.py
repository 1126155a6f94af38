"""Registered scenarios: a scenario file's keys given as a table (the map itself in
``radio_map``), checked as a file is; registered by name in the process, found by resolvers
when unknown, handed to a child process; their wire message."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from uavoran.env import scenarios
from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.scenario_file import scenario_from_table
from uavoran.env.wire import scenario_from_proto, scenario_to_proto
from uavoran.errors import UserError
from uavoran.radio.radiomap import RadioMap

LAUNCH = {"x_min_m": 20.0, "x_max_m": 120.0, "y_min_m": 20.0, "y_max_m": 120.0}
TARGET = {"x_min_m": 300.0, "x_max_m": 380.0, "y_min_m": 200.0, "y_max_m": 280.0}


def town_map() -> RadioMap:
    """400 x 300 m at 10 m, a block of roofs above the 100 m altitude at [200, 250] x
    [100, 150] m."""
    outage = np.random.default_rng(0).uniform(0.0, 0.5, (30, 40))
    roofs = np.zeros((30, 40))
    roofs[10:15, 20:25] = 120.0
    meta = {"sites_m": [[50.0, 250.0, 25.0]]}
    return RadioMap(10 - 20 * outage, outage, 10.0, name="t", meta=meta, building_height_m=roofs)


def table(**changes: object) -> dict[str, object]:
    """A town's keys; a change to None removes the key."""
    keys = {
        "name": "town",
        "max_steps": 120,
        "launch_area": dict(LAUNCH),
        "target_area": dict(TARGET),
        "radio_map": town_map().to_npz_bytes(),
    }
    keys.update(changes)
    return {k: v for k, v in keys.items() if v is not None}


@pytest.fixture
def forget() -> Iterator[list[str]]:
    """Names to unregister after the test."""
    names: list[str] = []
    yield names
    for name in names:
        scenarios.unregister(name)


def test_a_table_is_a_scenario_and_its_map() -> None:
    scenario, radio_map = scenario_from_table(table(description="a town"))
    assert (scenario.name, scenario.description, scenario.max_steps) == ("town", "a town", 120)
    assert scenario.launch_area == scenarios.Area(**LAUNCH)
    assert radio_map.shape == (30, 40) and radio_map.nofly.sum() == 25
    again = scenario_from_table(table(description="a town", radio_map=town_map()))[0]
    assert again == scenario  # a map object too


@pytest.mark.parametrize(
    ("changes", "field", "reason"),
    [
        ({"radio_map": None}, "radio_map", "missing"),
        ({"radio_map": b"not a zip"}, "radio_map", "not a .npz file"),
        ({"radio_map": 3}, "radio_map", "must be the content of a .npz"),
        ({"target_area": {**TARGET, "x_max_m": 450.0}}, "target_area", "not inside"),
        ({"launch_area": {**LAUNCH, "x_min_m": 130.0}}, "launch_area", "not a proper rectangle"),
        (
            {
                "launch_area": {
                    "x_min_m": 205.0,
                    "x_max_m": 245.0,
                    "y_min_m": 105.0,
                    "y_max_m": 145.0,
                }
            },
            "launch_area",
            "no free cell",
        ),
        ({"max_steps": 0}, "max_steps", "int > 0"),
        ({"max_steps": True}, "max_steps", "int > 0"),
        ({"max_steps": None}, "max_steps", "missing"),
        ({"name": None}, "name", "missing"),
        ({"name": "a/b"}, "name", "not a scenario name"),
        ({"name": "env2"}, "name", "built-in"),
        ({"name": "generated-8"}, "name", "built-in"),
    ],
)
def test_every_mistake_is_one_line_naming_the_field(
    changes: dict[str, object], field: str, reason: str
) -> None:
    with pytest.raises(UserError) as caught:
        scenario_from_table(table(**changes))
    message = str(caught.value)
    assert message.startswith(f"scenario: {field}: ") and reason in message, message
    assert "\n" not in message


def test_unknown_keys_and_map_metadata_are_refused() -> None:
    with pytest.raises(UserError, match=r"^scenario: unknown key p2m; known keys: name,"):
        scenario_from_table(table(p2m={}))
    bad_sites = town_map()
    bad_sites.meta = {"sites_m": [[1.0, 2.0]]}
    with pytest.raises(UserError, match=r"^scenario: radio_map: its meta sites_m must be"):
        scenario_from_table(table(radio_map=bad_sites))


def test_a_registered_scenario_is_known_by_name_until_unregistered(
    forget: list[str],
) -> None:
    forget.append("town")
    scenario, radio_map = scenario_from_table(table())
    registered = scenarios.register(scenario, radio_map)
    assert scenarios.get_scenario("town") is registered
    assert scenarios.get_named_scenario("town").source == "registered"
    assert registered.radio_map().name == "town" and registered.to_dict()["size_m"] == [400, 300]
    assert "town" in scenarios.registered_names()
    assert TrajectoryCore(EnvConfig(scenario="town"), 2).radio_map.shape == (30, 40)
    with pytest.raises(UserError, match="built-in"):
        scenarios.register(scenarios.get_scenario("base"), radio_map)
    scenarios.unregister("town")
    with pytest.raises(UserError, match="unknown scenario 'town'"):
        scenarios.get_scenario("town")


def test_resolvers_are_asked_for_valid_unknown_names_only(forget: list[str]) -> None:
    forget.append("town")
    asked: list[str] = []
    found = scenario_from_table(table())

    def resolver(name: str) -> tuple[scenarios.Scenario, RadioMap] | None:
        asked.append(name)
        return found if name == "town" else None

    scenarios.add_resolver(resolver)
    try:
        assert scenarios.get_scenario("town").source == "registered"
        assert scenarios.get_scenario("town").name == "town"  # registered: asked once
        for name in ("nowhere", "../etc", "x.toml", "generated"):
            with pytest.raises(UserError):
                scenarios.get_named_scenario(name)
    finally:
        scenarios.remove_resolver(resolver)
    assert asked == ["town", "nowhere"]
    scenarios.unregister("town")
    with pytest.raises(UserError):
        scenarios.get_scenario("town")


def test_a_child_process_gets_the_registered_scenarios_it_flies(forget: list[str]) -> None:
    forget.append("town")
    scenarios.register(*scenario_from_table(table()))
    entries = scenarios.export_registered("town")
    assert scenarios.export_registered("base") == scenarios.export_registered("generated") == []
    scenarios.unregister("town")
    scenarios.import_registered(entries)  # what the child does
    again = scenarios.get_scenario("town")
    assert again.definition() == {k: v for k, v in table().items() if k != "radio_map"} | {
        "description": "registered scenario"
    }
    assert (again.radio_map().outage == town_map().outage).all()


def test_the_wire_message_round_trips() -> None:
    scenario, radio_map = scenario_from_table(table())
    message = scenario_to_proto(scenario, radio_map)
    assert message.radio_map.name == "town" and message.max_steps == 120
    back, back_map = scenario_from_proto(message)
    assert back == scenario and (back_map.outage == radio_map.outage).all()
    message.max_steps = 0
    with pytest.raises(UserError, match="max_steps"):
        scenario_from_proto(message)


def test_a_map_round_trips_through_npz_bytes() -> None:
    radio_map = town_map()
    back = RadioMap.from_npz_bytes(radio_map.to_npz_bytes())
    assert (back.outage == radio_map.outage).all() and back.meta == radio_map.meta
    assert (back.building_height_m == radio_map.building_height_m).all()
