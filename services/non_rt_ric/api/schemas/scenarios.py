"""Schemas of ``/v1/scenarios`` and ``/v1/demand``."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

from services.non_rt_ric.api.schemas.common import (
    MAX_USERS,
    AreaBody,
    Finite,
    Point,
    ScenarioName,
    Target,
)
from services.non_rt_ric.core.scenarios import Within
from uavoran.demand import DemandResult
from uavoran.link import DemandConfig


class ScenarioInfo(BaseModel):
    """A scenario: its map, altitude, O-RU sites, launch and target areas, S_max."""

    name: str
    description: str
    source: Literal["simulated", "raytraced", "registered"] = Field(
        description="registered: POST /v1/scenarios"
    )
    size_m: list[float] = Field(description="width and height of the map [m]")
    extent_m: list[float] = Field(description="x_min, x_max, y_min, y_max of the map [m]")
    cell_size_m: float
    altitude_m: float = Field(description="UAV altitude of the radio map [m]")
    max_steps: int = Field(description="S_max, the step budget of an episode")
    launch_area: AreaBody
    target_area: AreaBody
    sites_m: list[list[float]] = Field(description="O-RU sites: [x_m, y_m, height_m]")


class ScenarioList(BaseModel):
    """``GET /v1/scenarios``."""

    scenarios: list[ScenarioInfo]


_AREA = {
    "type": "object",
    "description": "x_min_m, x_max_m, y_min_m, y_max_m [m], in the map's coordinates",
    "properties": {k: {"type": "number"} for k in ("x_min_m", "x_max_m", "y_min_m", "y_max_m")},
}
# fields the library checks (any JSON value passes pydantic), documented as what they should be
NameField = Annotated[
    Any,
    WithJsonSchema({"type": "string", "description": "1-64 of A-Z a-z 0-9 _ . -, not a library's"}),
]
TextField = Annotated[Any, WithJsonSchema({"type": "string"})]
StepsField = Annotated[Any, WithJsonSchema({"type": "integer", "description": "S_max, > 0"})]
AreaField = Annotated[Any, WithJsonSchema(_AREA)]
MapField = Annotated[
    Any,
    WithJsonSchema(
        {"type": "string", "format": "byte", "description": "base64 of the map's .npz file"}
    ),
]


class ScenarioUpload(BaseModel):
    """``POST /v1/scenarios``: the keys of a scenario file (``uavoran.env.scenario_file``),
    with the radio map itself in ``radio_map``: the base64 of its ``.npz`` file. Every key is
    checked as the command line checks a scenario file; a mistake is a 422 whose detail is
    one line naming the field."""

    model_config = ConfigDict(extra="allow")

    name: NameField = None
    description: TextField = None
    max_steps: StepsField = None
    launch_area: AreaField = None
    target_area: AreaField = None
    radio_map: MapField = None

    def table(self) -> dict[str, Any]:
        """The keys given (null ones left out, unknown ones kept for the checks to name)."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class DemandOptions(BaseModel):
    """How p* is chosen."""

    sinr_threshold_db: Finite = Field(
        DemandConfig().sinr_threshold_db, ge=-30.0, le=60.0, description="served SINR [dB]"
    )
    within: Within = Field(
        "target-area",
        description="candidate UAV positions: free cells of the scenario's target area (the "
        "environment's episodes, which the UAV fine-tunes on, draw their targets there), or "
        "of the whole map (as `uavoran demand` does by default)",
    )


class DemandRequest(DemandOptions):
    """``POST /v1/demand`` (an unknown key is a 422 naming it)."""

    model_config = ConfigDict(extra="forbid")

    scenario: ScenarioName
    users: list[Point] = Field(min_length=1, max_length=MAX_USERS)


class DemandAnswer(BaseModel):
    """p* and the users it serves."""

    target: Target
    served_users: int
    served_fraction: float
    user_sinr_db: list[float] = Field(description="SINR of every user at p* [dB]")

    @classmethod
    def of(cls, result: DemandResult) -> DemandAnswer:
        """The answer of a demand identification."""
        return cls.model_validate(result.to_dict())
