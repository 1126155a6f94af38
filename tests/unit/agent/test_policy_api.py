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


def test_the_module_prefix_makes_the_env_without_an_import(tmp_path) -> None:
    import subprocess
    import sys

    code = (
        "import gymnasium as gym\n"
        "env = gym.make('uavoran.env:uavoran/UavTrajectory-v0', scenario='env1')\n"
        "print(env.reset(seed=0)[0]['node'].shape)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip().endswith("(2,)")
