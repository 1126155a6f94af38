"""Request and response schemas of the REST API."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from services.validation import key_chunk


class ActionIn(BaseModel):
    """``POST /v1/action``: the UAV, its scenario and its observation (the REST twin of
    ``uavoran.v1.ActionRequest``)."""

    model_config = ConfigDict(extra="forbid", use_attribute_docstrings=True)

    uav_id: Annotated[str, key_chunk("uav id")]
    scenario: Annotated[str, key_chunk("scenario")]
    model_id: Annotated[str, key_chunk("model id")] | None = None
    """Model to use; absent or null: the latest model of the scenario."""
    observation: Annotated[list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=1)]
    """The environment's observation vector (its length is the model's ``obs_dim``)."""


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
