"""A trained model works where a user takes it: the policy makes the env it reads, a
mismatched observation names the way to that env, the env refuses a bad observation kind and
a bad action with a reason, and Stable-Baselines3's ``evaluate_policy`` runs on both kinds of
project model."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavoran
import uavoran.env
from uavoran.errors import UserError


@pytest.mark.parametrize(
    ("name", "observation"), [("mlp-generalist", "egocentric"), ("generalist", "map")]
)
def test_a_policy_makes_the_env_it_reads_and_flies_it(name: str, observation: str) -> None:
    policy = uavoran.load_policy(name)
    assert policy.env_kwargs["observation"] == observation
    env = policy.make_env(scenario="env1")
    obs, _info = env.reset(seed=3)
    done = False
    while not done:
        obs, _reward, terminated, truncated, _info = env.step(policy(obs))
        done = terminated or truncated
    with pytest.raises(UserError, match="would change its observation"):
        policy.make_env(scenario="env1", observation="position")


def test_an_observation_the_model_does_not_read_names_the_env_that_fits() -> None:
    policy = uavoran.load_policy("mlp-generalist")
    env = gym.make(uavoran.env.ENV_ID, scenario="env1", observation="patch")
    obs, _info = env.reset(seed=0)
    with pytest.raises(UserError, match=r"'egocentric'.*policy\.make_env\(scenario=\.\.\.\)"):
        policy(obs)


def test_a_bad_observation_kind_or_action_is_refused_with_the_choices() -> None:
    with pytest.raises(UserError, match="observation 'bogus' is not one of 'patch'"):
        gym.make(uavoran.env.ENV_ID, observation="bogus")
    env = gym.make(uavoran.env.ENV_ID, scenario="env1")
    env.reset(seed=0)
    for bad in (7, -1, 2.5, True, "1"):
        with pytest.raises(ValueError, match=r"an integer in 0\.\.3"):
            env.step(bad)
    env.step(np.int64(1))  # numpy integers are actions too


@pytest.mark.parametrize("name", ["mlp-generalist", "generalist"])
def test_stable_baselines3_evaluates_a_project_policy(name: str) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    policy = uavoran.load_policy(name)
    envs = DummyVecEnv([lambda: policy.make_env(scenario="env1") for _ in range(2)])
    rewards, lengths = evaluate_policy(
        policy, envs, n_eval_episodes=4, deterministic=True, return_episode_rewards=True
    )
    assert len(rewards) == 4 and all(np.isfinite(rewards)) and min(lengths) > 0
    actions, state = policy.predict(envs.reset())
    assert actions.shape == (2,) and state is None
