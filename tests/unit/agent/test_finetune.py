"""The planning fine-tune: it starts exactly as its parent flies, and what it learns is the
reward its own flights were paid."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from uavoran.agent.finetune import FineTuneConfig, FineTuner
from uavoran.agent.pretrain import PretrainConfig, planning_model
from uavoran.agent.teacher import reward_map
from uavoran.env.map_observation import MapObserver
from uavoran.env.presets import training_env_config
from uavoran.env.rasters import LatticeRaster
from uavoran.model.planning import PlanningPolicy, PlanningQNetwork


def a_model():
    torch.manual_seed(0)
    config = PretrainConfig()
    return planning_model(PlanningQNetwork(config.network), config, {})


def test_with_nothing_learned_it_flies_as_its_parent() -> None:
    model = a_model()
    tuner = FineTuner(model, training_env_config("base"), FineTuneConfig(batch=4))
    tuner.core.reset(np.random.default_rng(3), np.arange(4))
    obs = MapObserver(tuner.core).observe()
    parent = PlanningPolicy.of(model).q_values(obs)
    np.testing.assert_allclose(tuner.policy().q_values(obs), parent)


def test_the_residual_makes_each_entered_node_pay_its_true_reward() -> None:
    env = replace(training_env_config("base"), map_error_db=6.0)
    tuner = FineTuner(a_model(), env, FineTuneConfig(batch=4, epsilon=0.0))
    tuner.fly_batch()
    assert tuner.residuals.nodes_known > 0
    # a new batch's plans: at every node entered so far, the corrected reward of entering it
    # is the true one (the teacher's reward on the true map) for the batch's targets
    tuner.core.reset(np.random.default_rng(5), np.arange(4))
    obs = tuner.observer.observe()
    maps, targets = torch.from_numpy(obs.maps()), torch.from_numpy(obs.targets)
    plan = tuner.network.replan(
        tuner.network.plan(maps, targets), tuner.residuals.of(obs.raster_keys, maps.shape[-2:])
    )
    true = LatticeRaster.of(tuner.core.true_maps[0], tuner.core.pos[0], env.step_m)
    key = next(iter(tuner.residuals.known))
    known = tuner.residuals.known[key]
    m = 0
    expected, _ = reward_map(true, obs.sources[m][1], env, tuner.scale)
    h, w = known.shape
    got = plan.reward[m, :h, :w].numpy()[known]
    # the learned distance rate is the network's: the residual holds it exact for the target
    # it was paid under; for another target it is off by (rate error) x (distance change)
    assert np.abs(got - expected[known]).max() < 0.05


def test_the_fine_tuned_model_file_flies_as_the_fine_tune_did(tmp_path) -> None:
    """Saved and loaded back, the residuals come with the weights: the loaded policy's Q is
    the fine-tune's, on map observations and on the registered env's Dict observation."""
    import gymnasium as gym

    import uavoran.env  # noqa: F401  (registers the env)
    from uavoran.model.checkpoint import load_model, save_model

    env = replace(training_env_config("base"), map_error_db=6.0)
    tuner = FineTuner(a_model(), env, FineTuneConfig(batch=4, epsilon=0.0))
    tuner.fly_batch()
    tuned = tuner.model({"episodes": 4})
    loaded = load_model(save_model(tmp_path / "model.safetensors", tuned))
    assert loaded.parent == tuner.parent.model_id and set(loaded.residuals) == set(
        tuner.residuals.maps
    )
    tuner.core.reset(np.random.default_rng(5), np.arange(4))
    obs = tuner.observer.observe()
    flown = PlanningPolicy.of(loaded)
    np.testing.assert_allclose(flown.q_values(obs), tuner.policy().q_values(obs), atol=1e-6)
    parent = PlanningPolicy.of(tuner.parent).q_values(obs)
    assert not np.allclose(flown.q_values(obs), parent)
    gym_env = gym.make("uavoran/UavTrajectory-v0", scenario="base", map_error_db=6.0)
    state, _ = gym_env.reset(seed=5)
    view = tuner.core.__class__(env, 1)
    view.reset(
        np.random.default_rng(0),
        np.arange(1),
        gym_env.unwrapped.core.pos[:1],
        gym_env.unwrapped.core.target[:1],
    )
    single = MapObserver(view).observe()
    np.testing.assert_allclose(flown.dict_q_values(state), flown.q_values(single)[0], atol=1e-5)
    from uavoran.model.residual import canvas_key

    assert canvas_key(np.asarray(state["map"])) in loaded.residuals  # the Dict view finds it
