"""Gymnasium environments and named scenarios; importing registers ``uavoran/UavTrajectory-v0``.

Only the registration happens on import (Gymnasium, no simulator): :mod:`uavoran.env.config`
stays light, and the names below load their modules when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

import gymnasium as gym

ENV_ID = "uavoran/UavTrajectory-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="uavoran.env.trajectory:UavTrajectoryEnv",
        vector_entry_point="uavoran.env.vector:UavTrajectoryVectorEnv",
    )

_LAZY = {
    "ACTION_NAMES": "uavoran.lattice",
    "EnvConfig": "uavoran.env.config",
    "RewardConfig": "uavoran.env.config",
    "SCENARIOS": "uavoran.env.scenarios",
    "Area": "uavoran.env.scenarios",
    "Scenario": "uavoran.env.scenarios",
    "get_scenario": "uavoran.env.scenarios",
}

__all__ = ["ENV_ID", *_LAZY]


def __getattr__(name: str) -> Any:
    """The re-exported names, imported from their modules on first use."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
