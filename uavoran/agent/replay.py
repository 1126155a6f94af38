"""Experience replay with n-step returns, collected from a vector env.

:class:`NStepCollector` turns per-step transitions of N parallel UAVs into n-step transitions
``(s_t, a_t, R_t, s_{t+k}, discount)`` with ``R_t = sum_{i<k} gamma^i r_{t+i}``:

* a full window (k = n) bootstraps with ``discount = gamma^n``;
* when an episode is truncated, every pending window is flushed with its real length k and
  bootstraps from the last observation with ``discount = gamma^k``;
* when an episode terminates, the pending windows are flushed with ``discount = 0``;
* no window ever spans two episodes;
* optionally (Watkins's cut), no window runs through an exploratory action after its first:
  when a UAV takes one, its pending windows are flushed with their real length k and
  bootstrap from the state where it is taken, so every multi-step return follows the greedy
  policy and exploration does not bias it.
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

    def __init__(
        self,
        num_envs: int,
        obs_dim: int,
        n_step: int,
        gamma: float,
    ):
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
        explored: np.ndarray | None = None,
    ) -> Transitions:
        """Add one step of every env; ``next_obs`` must be the real next observation (the
        final one for envs whose episode just ended). ``explored`` (optional) marks the envs
        whose action is exploratory: their pending windows end at ``obs`` first (Watkins's
        cut). Returns the transitions completed."""
        out: list[Transitions] = []
        if explored is not None:
            for i in np.flatnonzero(explored & (self.length > 0)):
                out.append(self._flush(i, obs[i], bootstrap=True))
        rows = np.arange(len(actions))
        self.obs[rows, self.length] = obs
        self.act[rows, self.length] = actions
        self.rew[rows, self.length] = rewards
        self.length += 1
        done = terminated | truncated

        full = np.flatnonzero((self.length == self.n) & ~done)
        if len(full):
            ret = np.tensordot(self.rew[full], self.powers[: self.n], axes=([1], [0]))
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
            out.append(self._flush(i, next_obs[i], bootstrap=not terminated[i]))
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

    def _flush(self, i: int | np.integer, last_obs: np.ndarray, bootstrap: bool) -> Transitions:
        """Every pending window of env ``i``, ending at ``last_obs`` (bootstrapping from it
        with ``gamma^k`` over the real length ``k``, or not at all)."""
        k = self.length[i]
        rew = self.rew[i, :k]
        # R_j = sum_{m >= j} gamma^(m-j) r_m for every start j of the pending windows
        ret = np.array([np.tensordot(self.powers[: k - j], rew[j:], axes=1) for j in range(k)])
        disc = self.powers[k - np.arange(k)] if bootstrap else np.zeros(k)
        self.length[i] = 0
        return Transitions(
            self.obs[i, :k].copy(),
            self.act[i, :k].copy(),
            ret,
            np.repeat(last_obs[None].astype(np.float32), k, axis=0),
            disc,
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

    def add(self, t: Transitions) -> np.ndarray:
        """Append a batch (overwriting the oldest when full); returns the slots it took."""
        idx = (self._next + np.arange(len(t))) % self.capacity
        self.obs[idx], self.next_obs[idx] = t.obs, t.next_obs
        self.action[idx], self.ret[idx], self.discount[idx] = t.action, t.ret, t.discount
        self._next = int((self._next + len(t)) % self.capacity)
        self.size = min(self.size + len(t), self.capacity)
        return idx

    def sample(self, batch_size: int, rng: np.random.Generator) -> Transitions:
        """A uniform minibatch."""
        return self._take(rng.integers(self.size, size=batch_size))

    def _take(self, idx: np.ndarray) -> Transitions:
        return Transitions(
            self.obs[idx], self.action[idx], self.ret[idx], self.next_obs[idx], self.discount[idx]
        )
