"""Exploration of a batch of UAVs: epsilon-greedy, optionally with held exploratory actions.

Held ("temporally extended") exploration keeps an exploratory action for ``hold_steps`` steps
(Dabney et al. 2021, "Temporally-Extended epsilon-Greedy Exploration"). A new exploratory
action starts with probability ``epsilon / hold_steps`` per step, so about the same fraction of
steps explores as with plain epsilon-greedy, but in straight runs: a run of 20 steps leaves a
route by 200 m and can find a corridor that single random moves, which the greedy policy undoes
at once, never reach.
"""

from __future__ import annotations

import numpy as np


class Exploration:
    """Per-UAV exploration state for ``n`` UAVs with ``n_actions`` actions."""

    def __init__(self, n: int, n_actions: int, hold_steps: int = 1):
        if hold_steps < 1:
            raise ValueError("hold_steps must be >= 1")
        self.n_actions, self.hold_steps = n_actions, hold_steps
        self.action = np.zeros(n, dtype=np.int64)
        self.left = np.zeros(n, dtype=np.int64)

    def __call__(self, greedy: np.ndarray, epsilon: float, rng: np.random.Generator) -> np.ndarray:
        """The actions to take: ``greedy`` where no exploratory action is held."""
        start = (self.left == 0) & (rng.random(len(greedy)) < epsilon / self.hold_steps)
        self.action[start] = rng.integers(self.n_actions, size=int(start.sum()))
        self.left[start] = self.hold_steps
        holding = self.left > 0
        self.left[holding] -= 1
        return np.where(holding, self.action, greedy)

    def end_episodes(self, done: np.ndarray) -> None:
        """Drop the held actions of UAVs whose episode ended."""
        self.left[done] = 0
