"""A saved model as a greedy policy: what the xApp serves and the UAV falls back to."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from uavoran.errors import UserError
from uavoran.model.acting import EnvReader
from uavoran.model.checkpoint import SavedModel
from uavoran.model.network import DuelingQNetwork, build_network
from uavoran.model.spec import ModelSpec

if TYPE_CHECKING:
    from uavoran.model.planning import PlanningPolicy


def inference_network(spec: ModelSpec, state: dict[str, torch.Tensor]) -> DuelingQNetwork:
    """The network ``spec`` describes, with weights ``state``, for inference only (raises
    ``RuntimeError`` if the weights do not fit it)."""
    network = build_network(spec)
    network.load_state_dict(state)
    return network.eval().requires_grad_(False)


class GreedyPolicy(EnvReader):
    """``argmax_a Q(s, a)`` of a saved model, on batches of observations.

    The network is rebuilt from the model's own spec (so its observation, layers and prior
    are the ones it was trained with, whatever today's defaults) and its weights loaded; it
    only ever runs inference.
    """

    def __init__(self, model: SavedModel) -> None:
        if model.plans:
            raise UserError(
                f"model {model.model_id} is a planning network: it reads the city's map, not a "
                "flat observation (uavoran.model.planning.PlanningPolicy flies it)"
            )
        self.model = model
        try:
            self.network = inference_network(model.flat_spec, model.state_dict)
        except RuntimeError as exc:
            raise UserError(f"model {model.model_id} does not fit its own spec: {exc}") from None

    @property
    def model_id(self) -> str:  # type: ignore[override]
        """Id of the model this policy acts with."""
        return self.model.model_id

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``observation`` and the settings of it this model was trained with."""
        from uavoran.agent.config import SHARED_OBSERVATION

        spec = self.model.flat_spec.observation
        settings = {name: getattr(spec, name) for name in SHARED_OBSERVATION}
        return {"observation": spec.kind, **settings}

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values, shape ``(batch, n_actions)``, of observations shaped ``(batch, obs_dim)``."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.model.obs_dim:
            raise UserError(
                f"observations of shape {obs.shape} do not fit model {self.model_id}: "
                f"expected (batch, {self.model.obs_dim}), the observation "
                f"{self.model.observation!r} it was trained on; policy.make_env(scenario=...) "
                f"makes that env (gym.make keywords: {self.env_kwargs})"
            )
        with torch.inference_mode():
            return self.network(torch.from_numpy(obs)).numpy()

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions, shape ``(batch,)``, of observations ``(batch, obs_dim)``."""
        return self.q_values(obs).argmax(axis=1)

    def __call__(self, obs: np.ndarray) -> np.ndarray | int:
        """Greedy actions: shape ``(batch,)`` for observations ``(batch, obs_dim)``; one
        action (an ``int``, as ``env.step`` takes it) for one observation ``(obs_dim,)``."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim == 1:
            return int(self.q_values(obs[None]).argmax(axis=1)[0])
        return self.actions(obs)


def policy_of(model: SavedModel) -> GreedyPolicy | PlanningPolicy:
    """The greedy policy of a loaded model, of either kind."""
    if model.plans:
        from uavoran.model.planning import PlanningPolicy

        return PlanningPolicy.of(model)
    return GreedyPolicy(model)


def load_policy(ref: str | Path) -> GreedyPolicy | PlanningPolicy:
    """The greedy policy of a saved model: a ``.safetensors`` path, or a shipped model's name
    (:data:`uavoran.model.generalist.SHIPPED_MODELS`). A flat model is called on an
    observation of ``gym.make("uavoran/UavTrajectory-v0", ...)`` built with the model's
    observation; a planning model on map observations
    (:class:`uavoran.env.map_observation.MapObserver`)."""
    from uavoran.model.generalist import load_model_ref

    return policy_of(load_model_ref(ref))
