"""``/v1/scenarios``: the library's scenarios and the registered ones (``POST``: a city's
radio map and areas, stored in the SDL), and pictures of their radio maps."""

from __future__ import annotations

import base64
import binascii
import logging
from typing import Any

from fastapi import APIRouter, HTTPException, Response, status

from services.non_rt_ric.api.deps import RegistryDep, RequireToken
from services.non_rt_ric.api.schemas.scenarios import ScenarioInfo, ScenarioList, ScenarioUpload
from services.non_rt_ric.bus.registry import Registry
from services.non_rt_ric.core import scenarios
from uavoran.env.scenario_file import scenario_from_table
from uavoran.env.scenarios import is_library, register, registered_names
from uavoran.env.wire import scenario_to_proto
from uavoran.errors import UserError
from uavoran.wire.errors import RemoteError, WireError
from uavoran.wire.messages import Error

log = logging.getLogger(__name__)

router = APIRouter(prefix="/v1/scenarios", tags=["scenarios"])

MAX_MAP_BASE64 = 64 * 2**20
"""Longest ``radio_map`` of a registration [base64 characters]."""

_REFUSED = {
    Error.CODE_ALREADY_EXISTS: (status.HTTP_409_CONFLICT, "scenario: name: "),
    Error.CODE_INVALID_ARGUMENT: (status.HTTP_422_UNPROCESSABLE_CONTENT, ""),
    Error.CODE_TOO_LARGE: (status.HTTP_413_CONTENT_TOO_LARGE, "scenario: radio_map: "),
}
"""The SDL's refusals of a registration: HTTP status, the field before its reason (the
others are a 502)."""


def _known(name: str) -> dict[str, Any]:
    try:
        return scenarios.describe(name)
    except UserError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


def _registered(registry: Registry) -> list[str]:
    """The registered scenarios: the SDL's, or the ones this rApp knows when it is silent."""
    try:
        return [s.name for s in registry.scenarios()]
    except WireError as exc:
        log.warning("registered scenarios listed from memory only: %s", exc)
        return registered_names()


@router.get("")
def list_scenarios(registry: RegistryDep) -> ScenarioList:
    """Every scenario, the library's then the registered ones, with its map size, altitude,
    O-RU sites, areas and S_max."""
    listed = [ScenarioInfo.model_validate(scenarios.describe(n)) for n in scenarios.names()]
    for name in _registered(registry):
        try:
            listed.append(ScenarioInfo.model_validate(scenarios.describe(name)))
        except (UserError, WireError) as exc:
            log.warning("registered scenario %r not listed: %s", name, exc)
    return ScenarioList(scenarios=listed)


def _table(body: ScenarioUpload) -> dict[str, Any]:
    """The scenario-file keys of a registration, ``radio_map`` decoded (422 if it is not
    base64, 413 if it is too long)."""
    table = body.table()
    encoded = table.get("radio_map")
    if encoded is None:
        return table
    if not isinstance(encoded, str):
        raise HTTPException(422, "scenario: radio_map: must be the base64 of a .npz radio map")
    if len(encoded) > MAX_MAP_BASE64:
        raise HTTPException(413, f"scenario: radio_map: longer than {MAX_MAP_BASE64} characters")
    try:
        table["radio_map"] = base64.b64decode(encoded, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise HTTPException(422, f"scenario: radio_map: not base64: {exc}") from None
    return table


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    dependencies=RequireToken,
    responses={
        200: {"model": ScenarioInfo, "description": "already registered, with this content"},
        409: {"description": "a library scenario's name, or registered with other content"},
        413: {"description": "the map is too large"},
        422: {"description": "a field the checks refuse: one line naming it"},
    },
)
def register_scenario(
    body: ScenarioUpload, registry: RegistryDep, response: Response
) -> ScenarioInfo:
    """Register a city: a scenario file's keys with the radio map itself (the base64 of its
    ``.npz`` file), checked as the command line checks a scenario file, then stored in the
    SDL (the map as a ``RadioMap``); missions and trainings may name it from then on. The
    same registration again is a 200; nothing is stored when it is refused."""
    table = _table(body)
    name = table.get("name")
    if isinstance(name, str) and is_library(name):
        raise HTTPException(409, f"scenario: name: {name!r} is a library scenario's name")
    try:
        scenario, radio_map = scenario_from_table(table)
    except UserError as exc:
        raise HTTPException(422, str(exc)) from None
    try:
        ack = registry.upload_scenario(scenario_to_proto(scenario, radio_map))
    except RemoteError as exc:
        if exc.code not in _REFUSED:
            raise
        code, field = _REFUSED[exc.code]
        raise HTTPException(code, f"{field}{exc.reason}") from None
    register(scenario, radio_map)
    log.info("scenario %s %s", scenario.name, "registered again" if ack.duplicate else "registered")
    response.status_code = status.HTTP_200_OK if ack.duplicate else status.HTTP_201_CREATED
    response.headers["Location"] = f"{router.prefix}/{scenario.name}"
    return ScenarioInfo.model_validate(scenarios.describe(scenario.name))


@router.get("/{name}")
def get_scenario(name: str) -> ScenarioInfo:
    """One scenario (404 naming the known ones if unknown)."""
    return ScenarioInfo.model_validate(_known(name))


@router.get(
    "/{name}/radiomap.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_radiomap_png(name: str) -> Response:
    """The outage map with the O-RU sites and the launch and target areas, as a PNG."""
    _known(name)
    return _png(scenarios.radiomap_png(name))


@router.get(
    "/{name}/outage.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_outage_png(name: str) -> Response:
    """The outage map alone, one pixel per cell, north up, no axes: a background to draw
    on in map coordinates (the scenario's ``extent_m``)."""
    _known(name)
    return _png(scenarios.outage_png(name))


def _png(content: bytes) -> Response:
    return Response(
        content=content, media_type="image/png", headers={"Cache-Control": "public, max-age=3600"}
    )
