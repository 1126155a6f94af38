"""Registered scenarios (:func:`uavoran.env.scenarios.register`) <-> ``uavoran.v1.Scenario``,
and the Shared Data Layer as the place a service finds one it does not know yet
(:class:`SdlScenarios`, a resolver for :func:`uavoran.env.scenarios.add_resolver`)."""

from __future__ import annotations

from typing import Any

import zenoh

from uavoran.env.scenario_file import scenario_from_table
from uavoran.env.scenarios import Area, Scenario
from uavoran.radio.radiomap import RadioMap
from uavoran.radio.wire import radiomap_from_proto, radiomap_to_proto
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import Area as AreaMessage
from uavoran.wire.messages import Error
from uavoran.wire.messages import Scenario as ScenarioMessage
from uavoran.wire.query import request


def _area(area: Area) -> AreaMessage:
    return AreaMessage(
        x_min_m=area.x_min_m, x_max_m=area.x_max_m, y_min_m=area.y_min_m, y_max_m=area.y_max_m
    )


def scenario_to_proto(scenario: Scenario, radio_map: RadioMap) -> ScenarioMessage:
    """The wire message of ``scenario`` flown on ``radio_map`` (the map named like it)."""
    map_message = radiomap_to_proto(radio_map)
    map_message.name = scenario.name
    return ScenarioMessage(
        name=scenario.name,
        description=scenario.description,
        launch_area=_area(scenario.launch_area),
        target_area=_area(scenario.target_area),
        max_steps=scenario.max_steps,
        radio_map=map_message,
    )


def scenario_table(message: ScenarioMessage) -> dict[str, Any]:
    """The scenario-file keys a message carries (:data:`~uavoran.env.scenario_file.
    TABLE_KEYS`; what it leaves unset is left out), its map as a :class:`RadioMap`.

    Raises:
        WireError: the map's arrays are not a valid map.
    """
    table: dict[str, Any] = {
        "name": message.name,
        "description": message.description,
        "max_steps": message.max_steps,
    }
    for key in ("launch_area", "target_area"):
        if message.HasField(key):
            area = getattr(message, key)
            table[key] = {f.name: getattr(area, f.name) for f in area.DESCRIPTOR.fields}
    if message.HasField("radio_map"):
        table["radio_map"] = radiomap_from_proto(message.radio_map)
    return table


def scenario_from_proto(message: ScenarioMessage) -> tuple[Scenario, RadioMap]:
    """The scenario of a wire message and its map, checked as a scenario file is
    (:func:`~uavoran.env.scenario_file.scenario_from_table`).

    Raises:
        UserError: a field the checks refuse (one line naming it).
        WireError: the map's arrays are not a valid map.
    """
    return scenario_from_table(scenario_table(message))


class SdlScenarios:
    """Finds registered scenarios in the Shared Data Layer: a resolver of scenario names
    (:func:`uavoran.env.scenarios.add_resolver`) querying
    ``oran/v1/sdl/scenarios/{name}`` on ``session``.

    Calling it answers the scenario and its map, or None when the SDL holds no such
    scenario; it raises :class:`~uavoran.wire.errors.ReplyTimeout` when the SDL does not
    answer within ``timeout_s`` [s] and :class:`RemoteError` when it refuses.
    """

    def __init__(self, session: zenoh.Session, *, timeout_s: float = 10.0) -> None:
        self.session = session
        self.timeout_s = timeout_s

    def __call__(self, name: str) -> tuple[Scenario, RadioMap] | None:
        """The registered scenario ``name`` and its map, or None."""
        try:
            message = request(
                self.session, keys.sdl_scenario(name), ScenarioMessage, timeout_s=self.timeout_s
            )
        except RemoteError as exc:
            if exc.code == Error.CODE_NOT_FOUND:
                return None
            raise
        return scenario_from_proto(message)
