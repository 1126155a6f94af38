"""A saved model as a greedy policy: what the xApp serves and the UAV falls back to."""

from __future__ import annotations

import numpy as np
import torch

from uavoran.agent.checkpoint import SavedModel
from uavoran.agent.config import TrainConfig
from uavoran.agent.dqn import build_network
from uavoran.agent.network import DuelingQNetwork
from uavoran.errors import UserError


def inference_network(
    obs_dim: int, n_actions: int, config: TrainConfig, state: dict[str, torch.Tensor]
) -> DuelingQNetwork:
    """The network ``config`` describes, with weights ``state``, for inference only (raises
    ``RuntimeError`` if the weights do not fit it)."""
    network = build_network(obs_dim, n_actions, config)
    network.load_state_dict(state)
    return network.eval().requires_grad_(False)


class GreedyPolicy:
    """``argmax_a Q(s, a)`` of a saved model, on batches of observations.

    The network is rebuilt from the model's own config (so its prior and features match
    the ones it was trained with) and its weights loaded; it only ever runs inference.
    """

    def __init__(self, model: SavedModel) -> None:
        self.model = model
        try:
            self.network = inference_network(
                model.obs_dim,
                model.n_actions,
                TrainConfig.from_dict(model.config),
                model.state_dict,
            )
        except RuntimeError as exc:
            raise UserError(f"model {model.model_id} does not fit its own config: {exc}") from None

    @property
    def model_id(self) -> str:
        """Id of the model this policy acts with."""
        return self.model.model_id

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values, shape ``(batch, n_actions)``, of observations shaped ``(batch, obs_dim)``."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.model.obs_dim:
            raise UserError(
                f"observations of shape {obs.shape} do not fit model {self.model_id}: "
                f"expected (batch, {self.model.obs_dim})"
            )
        with torch.inference_mode():
            return self.network(torch.from_numpy(obs)).numpy()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions, shape ``(batch,)``."""
        return self.q_values(obs).argmax(axis=1)
