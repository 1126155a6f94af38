"""Request and response schemas of the REST API."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.validation import key_chunk

Finite = Annotated[float, Field(allow_inf_nan=False)]


class PointIn(BaseModel):
    """A point of the scenario's map [m]."""

    model_config = ConfigDict(extra="forbid")

    x_m: Finite
    y_m: Finite


class UavStateIn(BaseModel):
    """Where the UAV is: what a planning model reads (the REST twin of
    ``uavoran.v1.UavState``)."""

    model_config = ConfigDict(extra="forbid", use_attribute_docstrings=True)

    position: PointIn
    """The UAV's position [m]."""
    target: PointIn
    """Its target [m]."""
    last_move: Annotated[int, Field(ge=-1, le=3)] = -1
    """The last move made (0..3); -1: none yet."""
    reach_tolerance_m: Annotated[Finite, Field(ge=0)] = 30.0
    """The target counts as reached within this distance [m]."""


class ActionIn(BaseModel):
    """``POST /v1/action``: the UAV, its scenario and its observation (a flat model) or state
    (a planning model): the REST twin of ``uavoran.v1.ActionRequest``."""

    model_config = ConfigDict(extra="forbid", use_attribute_docstrings=True)

    uav_id: Annotated[str, key_chunk("uav id")]
    scenario: Annotated[str, key_chunk("scenario")]
    model_id: Annotated[str, key_chunk("model id")] | None = None
    """Model to use; absent or null: the latest model of the scenario."""
    observation: Annotated[list[Finite], Field(min_length=1)] | None = None
    """A flat model's observation vector (its length is the model's ``obs_dim``)."""
    state: UavStateIn | None = None
    """A planning model's UAV state."""

    @model_validator(mode="after")
    def _one_of(self) -> ActionIn:
        if (self.observation is None) == (self.state is None):
            raise ValueError("give an observation (a flat model) or a state (a planning model)")
        return self


class ActionOut(BaseModel):
    """The greedy action (the REST twin of ``uavoran.v1.ActionReply``)."""

    model_config = ConfigDict(use_attribute_docstrings=True)

    action: int
    """Greedy action: the argmax of ``q_values``."""
    model_id: str
    """Model that answered."""
    q_values: list[float]
    """Q-value of every action."""
    latency_us: int
    """Time the xApp spent from the validated request to the reply [us]."""


class Health(BaseModel):
    """``GET /health``."""

    model_config = ConfigDict(use_attribute_docstrings=True)

    live: bool
    """The service answers (always true when there is an answer)."""
    ready: bool
    """The Zenoh session is open and the Shared Data Layer answers."""
    zenoh_open: bool
    sdl_reachable: bool
    models_cached: int
    """Distinct models loaded."""
    latest: dict[str, str]
    """Model id of the latest policy of each scenario loaded so far."""
