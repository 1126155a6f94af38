"""Dueling Double DQN learner: online and target networks, epsilon-greedy acting."""

from __future__ import annotations

from typing import overload

import numpy as np
import torch
from torch import nn

from uavoran.agent.config import TrainConfig, model_spec
from uavoran.agent.replay import Transitions
from uavoran.model.network import DuelingQNetwork, build_network


def _rows(
    terms: tuple[torch.Tensor, torch.Tensor], rows: slice
) -> tuple[torch.Tensor, torch.Tensor]:
    """The rows ``rows`` of both prior terms (views)."""
    return terms[0][rows], terms[1][rows]


def double_q_targets(
    online: nn.Module,
    target: nn.Module,
    batch: Transitions,
    next_prior: tuple[torch.Tensor, torch.Tensor] | None = None,
    online_next_q: torch.Tensor | None = None,
) -> torch.Tensor:
    """``R + discount * Q_target(s', argmax_a Q_online(s', a))`` (the double-Q target);
    ``next_prior`` is the networks' shared prior terms of ``s'``
    (:meth:`DuelingQNetwork.prior_terms`) and ``online_next_q`` is ``Q_online(s')``, when the
    caller has them."""
    with torch.no_grad():
        next_obs = torch.as_tensor(batch.next_obs)
        extra = {} if next_prior is None else {"prior_terms": next_prior}
        if online_next_q is None:
            online_next_q = online(next_obs, **extra)
        best = online_next_q.argmax(dim=1, keepdim=True)
        q_next = target(next_obs, **extra).gather(1, best).squeeze(1)
        return (
            torch.as_tensor(batch.ret, dtype=torch.float32)
            + torch.as_tensor(batch.discount, dtype=torch.float32) * q_next
        )


class DQNAgent:
    """Learns Q with Huber-loss double-Q updates; acts epsilon-greedily."""

    def __init__(self, obs_dim: int, n_actions: int, config: TrainConfig):
        self.config = config
        self.spec = model_spec(config, obs_dim, n_actions)
        """What the networks are (:func:`build_network` builds them from this alone)."""
        self.n_actions = n_actions
        self.online = build_network(self.spec)
        self.target = build_network(self.spec)
        self.target.load_state_dict(self.online.state_dict())
        self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.dqn.lr, fused=True)
        self._online_params: list[torch.Tensor] = list(self.online.parameters())
        self._target_params: list[torch.Tensor] = list(self.target.parameters())
        self.updates = 0

    def load_weights(self, state: dict[str, torch.Tensor], keep_map_memory: bool = True) -> None:
        """Warm start: online and target networks both take ``state``. Without
        ``keep_map_memory`` the position grid, a memory of the parent's city, starts afresh
        while the layers that read the observation keep what they learned."""
        self.online.load_state_dict(state)
        if not keep_map_memory and self.online.grid is not None:
            self.online.grid.reset_parameters()
        self.target.load_state_dict(self.online.state_dict())

    def load_base(self, state: dict[str, torch.Tensor]) -> None:
        """Warm start from a generalist: both networks take ``state`` as their frozen base
        (:meth:`DuelingQNetwork.load_base`); what they learn starts from zero."""
        self.online.load_base(state)
        self.target.load_state_dict(self.online.state_dict())

    @staticmethod
    def _argmax(network: DuelingQNetwork, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return network(torch.as_tensor(obs)).argmax(dim=1).numpy()

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a Q(s, a)`` of the online network for a batch of observations (acting)."""
        return self._argmax(self.online, obs)

    @property
    def policy_network(self) -> DuelingQNetwork:
        """The network that is evaluated and saved: the target network (the soft-updated
        average of the online one, which moves less between updates) when the config says
        ``deploy_target_network``, otherwise the online network."""
        return self.target if self.config.dqn.deploy_target_network else self.online

    def policy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a Q(s, a)`` of :attr:`policy_network` for a batch of observations."""
        return self._argmax(self.policy_network, obs)

    @overload
    def update(self, batch: Transitions, act_obs: None = None) -> None: ...
    @overload
    def update(self, batch: Transitions, act_obs: np.ndarray) -> np.ndarray: ...
    def update(self, batch: Transitions, act_obs: np.ndarray | None = None) -> np.ndarray | None:
        """One gradient step on a minibatch (Huber loss); soft-updates the target network.
        Given ``act_obs``, returns the greedy actions of those observations under the online
        network as it was before this step (what :meth:`greedy` would return): acting shares
        the pass over ``s'`` the double-Q target needs anyway, one network call fewer per
        vector step."""
        n, n_next = len(batch.obs), len(batch.next_obs)
        acting = batch.next_obs[:0] if act_obs is None else act_obs
        # s, s' and the acting observations in one array, read through views
        every = torch.as_tensor(np.concatenate([batch.obs, batch.next_obs, acting]))
        obs = every[:n]
        with torch.no_grad():  # the prior has no parameters: once for s, s' and acting
            terms = self.online.prior_terms(every)
            prior_obs = prior_ahead = prior_next = None
            if terms is not None:
                prior_obs = _rows(terms, slice(None, n))
                prior_ahead = _rows(terms, slice(n, None))
                prior_next = _rows(prior_ahead, slice(None, n_next))
            ahead = self.online(every[n:], prior_ahead)
        targets = double_q_targets(
            self.online, self.target, batch, prior_next, online_next_q=ahead[:n_next]
        )
        q = (
            self.online(obs, prior_obs)
            .gather(1, torch.as_tensor(batch.action).unsqueeze(1))
            .squeeze(1)
        )
        loss = nn.functional.smooth_l1_loss(q, targets, reduction="none").mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.online.parameters(), self.config.dqn.grad_clip)
        self.optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(
                self._target_params, self._online_params, self.config.dqn.target_tau
            )
        self.updates += 1
        return None if act_obs is None else ahead[n_next:].argmax(dim=1).numpy()
