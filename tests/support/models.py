"""Test models without training: the default network with its weights perturbed by a seed
(two seeds, two models that disagree), and random observations."""

from __future__ import annotations

import numpy as np
import torch

from uavoran.agent.config import model_spec
from uavoran.agent.transfer import default_config
from uavoran.env.core import TrajectoryCore
from uavoran.model.checkpoint import SavedModel, new_model_id
from uavoran.model.network import build_network

OBS_DIM = 250
N_ACTIONS = 4


def saved_model(seed: int, scenario: str = "base") -> SavedModel:
    """A model of the default config whose weights are drawn from ``seed``."""
    config = default_config(scenario)
    torch.manual_seed(seed)
    spec = model_spec(config, OBS_DIM, N_ACTIONS)
    network = build_network(spec)
    with torch.no_grad():
        for parameter in network.parameters():
            parameter.add_(0.05 * torch.randn_like(parameter))
    state = {name: tensor.clone() for name, tensor in network.state_dict().items()}
    return SavedModel(
        state_dict=state,
        model_id=f"{new_model_id(scenario, state)}-s{seed}",
        scenario=scenario,
        parent=None,
        spec=spec,
        config=config.to_dict(),
        metrics={},
    )


def observations(n: int, seed: int = 0) -> np.ndarray:
    """``n`` random float32 observations, shape ``(n, OBS_DIM)``."""
    return np.random.default_rng(seed).random((n, OBS_DIM), dtype=np.float32)


FINETUNE = {"eval_episodes": 20, "eval_every_episodes": 20, "learning_starts": 200}


def untrained_base() -> SavedModel:
    """A base model that flies straight (the prior, zero-initialised heads): no training."""
    config = default_config("base")
    obs_dim = TrajectoryCore(config.env, 1).obs_dim
    torch.manual_seed(0)
    spec = model_spec(config, obs_dim, 4)
    state = build_network(spec).state_dict()
    return SavedModel(state, new_model_id("base", state), "base", None, spec, config.to_dict(), {})
