"""Schemas every resource uses: points and areas, scenario names and ids checked as they
arrive, p*, and the health answer. Request bodies validate everything they can without
touching the network (a scenario's existence and map are the route's to check, once): an
invalid one is answered 422 with the reason."""

from __future__ import annotations

from typing import Annotated, Literal, Self

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.validation import key_chunk
from uavoran.env.scenarios import Area
from uavoran.wire.messages import Area as AreaMessage

MAX_USERS = 10_000
"""Most user positions a request may carry."""

Finite = Annotated[float, Field(allow_inf_nan=False)]


ScenarioName = Annotated[
    str,
    Field(min_length=1, max_length=128, description="a scenario (GET /v1/scenarios)"),
    key_chunk("scenario"),
]
Id = Annotated[
    str,
    Field(
        min_length=1,
        max_length=128,
        description="not starting with @, without / * $ ? # or whitespace",
    ),
    key_chunk(),
]


class Point(BaseModel):
    """A point on the ground [m], in the scenario's map coordinates."""

    model_config = ConfigDict(extra="forbid")

    x_m: Finite
    y_m: Finite


class AreaBody(BaseModel):
    """An axis-aligned rectangle [m]."""

    model_config = ConfigDict(extra="forbid")

    x_min_m: Finite
    x_max_m: Finite
    y_min_m: Finite
    y_max_m: Finite

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not (self.x_min_m < self.x_max_m and self.y_min_m < self.y_max_m):
            raise ValueError("an area needs x_min_m < x_max_m and y_min_m < y_max_m")
        return self

    def area(self) -> Area:
        """The library's area."""
        return Area(self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m)

    @classmethod
    def of(cls, area: Area | AreaMessage) -> AreaBody:
        """The body of a library area or an ``Area`` message."""
        return cls(
            x_min_m=area.x_min_m, x_max_m=area.x_max_m, y_min_m=area.y_min_m, y_max_m=area.y_max_m
        )


def points_xy_m(points: list[Point]) -> np.ndarray:
    """Points as an ``(N, 2)`` array [m]."""
    return np.array([(p.x_m, p.y_m) for p in points], dtype=float).reshape(-1, 2)


class Health(BaseModel):
    """``GET /health``: 200 when the Zenoh session is open and the SDL answers, else 503."""

    status: Literal["ok", "unavailable"]
    zenoh: Literal["open", "closed"]
    sdl: Literal["reachable", "unreachable"]
    trainings: dict[str, int] = Field(description="training jobs per status")
    missions: dict[str, int] = Field(
        description="this rApp's missions per status (not_reached: flown without reaching "
        "the target)"
    )


class Target(BaseModel):
    """The UAV position p* [m]."""

    x_m: float
    y_m: float
    altitude_m: float
