"""Gymnasium environments and named scenarios; importing registers ``uavoran/UavTrajectory-v0``."""

import gymnasium as gym

from uavoran.env.core import ACTION_NAMES, EnvConfig, RewardConfig
from uavoran.env.scenarios import SCENARIOS, Area, Scenario, get_scenario

ENV_ID = "uavoran/UavTrajectory-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="uavoran.env.trajectory:UavTrajectoryEnv",
        vector_entry_point="uavoran.env.vector:UavTrajectoryVectorEnv",
    )

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "SCENARIOS",
    "Area",
    "EnvConfig",
    "RewardConfig",
    "Scenario",
    "get_scenario",
]
