"""The README's Python API: load a model, act in the registered env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import uavoran
import uavoran.env


def test_the_mlp_generalist_flies_the_registered_env_to_its_target() -> None:
    env = gym.make("uavoran/UavTrajectory-v0", scenario="env2", observation="egocentric")
    policy = uavoran.load_policy("mlp-generalist")
    obs, _ = env.reset(seed=0)
    for _ in range(10_000):  # truncation at S_max ends it first
        action = policy(obs)
        assert isinstance(action, int)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert terminated  # zero-shot, the generalist reaches env2's targets
    batch = np.stack([obs, obs])
    assert policy(batch).shape == (2,)


def test_the_planning_generalist_flies_the_registered_env_to_its_target() -> None:
    env = gym.make("uavoran/UavTrajectory-v0", scenario="env2")  # the map observation
    policy = uavoran.load_policy("generalist")
    obs, _ = env.reset(seed=0)
    for _ in range(10_000):
        action = policy(obs)
        assert isinstance(action, int)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert terminated
