"""Experience replay with n-step returns, collected from a vector env.

:class:`NStepCollector` turns per-step transitions of N parallel UAVs into n-step transitions
``(s_t, a_t, R_t, s_{t+k}, discount)`` with ``R_t = sum_{i<k} gamma^i r_{t+i}``:

* a full window (k = n) bootstraps with ``discount = gamma^n``;
* when an episode is truncated, every pending window is flushed with its real length k and
  bootstraps from the last observation with ``discount = gamma^k``;
* when an episode terminates, the pending windows are flushed with ``discount = 0``;
* no window ever spans two episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Transitions:
    """A batch of n-step transitions."""

    obs: np.ndarray
    action: np.ndarray
    ret: np.ndarray
    next_obs: np.ndarray
    discount: np.ndarray

    def __len__(self) -> int:
        return len(self.action)


class NStepCollector:
    """Sliding n-step windows for ``num_envs`` parallel episodes."""

    def __init__(self, num_envs: int, obs_dim: int, n_step: int, gamma: float):
        self.n, self.gamma = n_step, gamma
        self.obs = np.zeros((num_envs, n_step, obs_dim), dtype=np.float32)
        self.act = np.zeros((num_envs, n_step), dtype=np.int64)
        self.rew = np.zeros((num_envs, n_step), dtype=np.float64)
        self.length = np.zeros(num_envs, dtype=np.int64)
        self.powers = gamma ** np.arange(n_step + 1)

    def push(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> Transitions:
        """Add one step of every env; ``next_obs`` must be the real next observation (the
        final one for envs whose episode just ended). Returns the transitions completed."""
        rows = np.arange(len(actions))
        self.obs[rows, self.length] = obs
        self.act[rows, self.length] = actions
        self.rew[rows, self.length] = rewards
        self.length += 1
        done = terminated | truncated
        out: list[Transitions] = []

        full = np.flatnonzero((self.length == self.n) & ~done)
        if len(full):
            ret = self.rew[full] @ self.powers[: self.n]
            out.append(
                Transitions(
                    self.obs[full, 0].copy(),
                    self.act[full, 0].copy(),
                    ret,
                    next_obs[full].astype(np.float32),
                    np.full(len(full), self.powers[self.n]),
                )
            )
            self.obs[full, :-1] = self.obs[full, 1:]
            self.act[full, :-1] = self.act[full, 1:]
            self.rew[full, :-1] = self.rew[full, 1:]
            self.length[full] -= 1

        for i in np.flatnonzero(done):
            k = self.length[i]
            rew = self.rew[i, :k]
            # R_j = sum_{m >= j} gamma^(m-j) r_m for every start j of the pending windows
            ret = np.array([rew[j:] @ self.powers[: k - j] for j in range(k)])
            disc = np.zeros(k) if terminated[i] else self.powers[k - np.arange(k)]
            out.append(
                Transitions(
                    self.obs[i, :k].copy(),
                    self.act[i, :k].copy(),
                    ret,
                    np.repeat(next_obs[i : i + 1].astype(np.float32), k, axis=0),
                    disc,
                )
            )
            self.length[i] = 0
        if not out:
            d = self.obs.shape[2]
            empty = np.zeros((0, d), dtype=np.float32)
            return Transitions(empty, np.zeros(0, np.int64), np.zeros(0), empty, np.zeros(0))
        return Transitions(
            *(
                np.concatenate([getattr(t, f) for t in out])
                for f in ("obs", "action", "ret", "next_obs", "discount")
            )
        )


class ReplayBuffer:
    """A ring buffer of n-step transitions, sampled uniformly."""

    def __init__(self, capacity: int, obs_dim: int):
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.action = np.zeros(capacity, dtype=np.int64)
        self.ret = np.zeros(capacity, dtype=np.float32)
        self.discount = np.zeros(capacity, dtype=np.float32)
        self.size = 0
        self._next = 0

    def add(self, t: Transitions) -> None:
        """Append a batch (overwriting the oldest when full)."""
        idx = (self._next + np.arange(len(t))) % self.capacity
        self.obs[idx], self.next_obs[idx] = t.obs, t.next_obs
        self.action[idx], self.ret[idx], self.discount[idx] = t.action, t.ret, t.discount
        self._next = int((self._next + len(t)) % self.capacity)
        self.size = min(self.size + len(t), self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Transitions:
        """A uniform minibatch."""
        idx = rng.integers(self.size, size=batch_size)
        return Transitions(
            self.obs[idx], self.action[idx], self.ret[idx], self.next_obs[idx], self.discount[idx]
        )
