"""Schemas of ``/v1/scenarios`` and ``/v1/demand``."""

from __future__ import annotations

from typing import Literal, Self

from pydantic import BaseModel, Field, model_validator

from services.non_rt_ric.api.schemas.common import (
    MAX_USERS,
    AreaBody,
    Finite,
    Point,
    ScenarioName,
    Target,
    check_inside,
    points_xy_m,
)
from services.non_rt_ric.core.scenarios import Within
from uavoran.demand import DemandConfig, DemandResult


class ScenarioInfo(BaseModel):
    """A scenario: its map, altitude, O-RU sites, launch and target areas, S_max."""

    name: str
    description: str
    source: Literal["simulated", "raytraced"]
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
    """``POST /v1/demand``."""

    scenario: ScenarioName
    users: list[Point] = Field(min_length=1, max_length=MAX_USERS)

    @model_validator(mode="after")
    def _users_inside(self) -> Self:
        check_inside(self.scenario, points_xy_m(self.users), "user(s)")
        return self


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
