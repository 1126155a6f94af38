"""The planning fine-tune: it starts exactly as its parent flies, and what it learns is the
reward its own flights were paid."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from uavoran.agent.finetune import FineTuneConfig, FineTuner, ResidualPolicy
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
    np.testing.assert_allclose(ResidualPolicy(tuner.network, tuner.residuals).q_values(obs), parent)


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
        tuner.network.plan(maps, targets), tuner.residuals.of(obs.keys, maps.shape[-2:])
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
