"""The registered env's default observation: the city's map, the UAV's node, the target, the
last move and the egocentric patches, as a ``Dict`` of fixed spaces that Gymnasium's checker
and Stable-Baselines3 accept, and that the planning policy flies."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavoran.env  # noqa: F401 - registers the env
from uavoran.env import ENV_ID
from uavoran.env.vector import UavTrajectoryVectorEnv
from uavoran.model.planning import PlanningPolicy, PlanningQNetwork
from uavoran.model.spec import PlanningConfig


def test_the_default_observation_is_the_map_and_passes_the_checker() -> None:
    env = gym.make(ENV_ID, scenario="base")
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert set(env.observation_space.spaces) == {"map", "node", "target", "last_move", "patches"}
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=1)
    assert obs in env.observation_space
    # the map is the city's: no-fly where the map's no-fly cells are, not valid off the map
    h, w = env.unwrapped.radio_map.shape
    assert obs["map"][3, :h, :w].all() and not obs["map"][3, h:, :].any()
    assert obs["last_move"] == 0
    obs, *_ = env.step(3)
    assert obs["last_move"] in (0, 4)  # refused, or moved right


def test_the_planning_policy_flies_the_registered_env() -> None:
    env = gym.make(ENV_ID, scenario="base")
    policy = PlanningPolicy(PlanningQNetwork(PlanningConfig()))
    obs, _ = env.reset(seed=0)
    action = policy(obs)
    assert isinstance(action, int) and 0 <= action < 4
    np.testing.assert_array_equal(policy.dict_q_values(obs), policy.dict_q_values(obs))


def test_stable_baselines3_trains_on_it() -> None:
    from stable_baselines3 import PPO

    env = gym.make(ENV_ID, scenario="base", max_steps=16)
    model = PPO(
        "MultiInputPolicy", env, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu"
    )
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=32)
    after = list(model.policy.parameters())
    assert any(
        not np.allclose(b.numpy(), a.detach().numpy()) for b, a in zip(before, after, strict=True)
    )
    obs, _ = env.reset(seed=2)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))


def test_the_vector_env_stays_flat() -> None:
    assert UavTrajectoryVectorEnv(2, scenario="base").single_observation_space.shape == (492,)
    with pytest.raises(ValueError, match="flat observations"):
        UavTrajectoryVectorEnv(2, scenario="base", observation="map")
