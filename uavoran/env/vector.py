"""A native batched vector env: N UAVs stepped in one numpy call."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.presets import default_env_config


class UavTrajectoryVectorEnv(VectorEnv):
    """``num_envs`` independent UAVs in one scenario, stepped together.

    Same spaces, dynamics and rewards as :class:`~uavoran.env.trajectory.UavTrajectoryEnv`.
    Autoreset is same-step: when a UAV's episode ends, the returned observation is already the
    first of its next episode, and ``infos["final_obs"]`` (``(N, obs_dim)``, valid where
    ``infos["_final_obs"]``) holds the observation it ended in. ``infos`` also carries
    per-UAV arrays ``outage``, ``refused``, ``reached``, ``distance_m``, ``distance_term_km``
    (see :meth:`TrajectoryCore.step`) and ``steps`` (the length of the episode just stepped).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012
    single_observation_space: gym.spaces.Box
    single_action_space: gym.spaces.Discrete

    def __init__(self, num_envs: int = 16, config: EnvConfig | None = None, **overrides: Any):
        if config:
            self.config = replace(config, **overrides)
        else:  # flat observations: the egocentric one by default
            self.config = default_env_config(**({"observation": "egocentric"} | overrides))
        if self.config.observation == "map":
            raise ValueError(
                "the vector env gives flat observations; observation='map' is the single env's "
                "(gym.make), or uavoran.env.map_observation.MapObserver over many UAVs"
            )
        self.num_envs = num_envs
        self.core = TrajectoryCore(self.config, num_envs)
        low, high = self.core.observation_bounds()
        self.single_observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = gym.spaces.Discrete(4)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._all = np.arange(num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(
                seed if isinstance(seed, int) else seed[0]
            )
            self.core.reset_queues()
        options = options or {}
        self.core.reset(
            self.np_random, self._all, options.get("start_xy_m"), options.get("target_xy_m")
        )
        return self.core.observe(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        out = self.core.step(self._checked(actions))
        done = out["terminated"] | out["truncated"]
        infos: dict[str, Any] = {
            key: out[key]
            for key in ("outage", "refused", "reached", "distance_m", "distance_term_km")
        }
        infos["steps"] = self.core.steps.copy()
        if done.any():
            infos["final_obs"] = self.core.observe()
            infos["_final_obs"] = done
            self.core.reset(self.np_random, np.flatnonzero(done))
        return (
            self.core.observe(),
            out["reward"].astype(np.float32),
            out["terminated"],
            out["truncated"],
            infos,
        )

    def _checked(self, actions: np.ndarray) -> np.ndarray:
        """``actions`` as int64, or a ValueError saying what a batch of actions must be (a
        negative one would otherwise index the moves from the end)."""
        given = np.asarray(actions)
        n_moves = int(self.single_action_space.n)
        if (
            given.shape != (self.num_envs,)
            or given.dtype.kind not in "iu"
            or given.min(initial=0) < 0
            or given.max(initial=0) >= n_moves
        ):
            raise ValueError(
                f"actions must be {self.num_envs} integers in 0..{n_moves - 1}, one per UAV "
                f"(uavoran.env.ACTION_NAMES names them); got shape {given.shape}, dtype "
                f"{given.dtype}"
                + (
                    f", values {given.min()}..{given.max()}"
                    if given.size and given.dtype.kind in "iuf"
                    else ""
                )
            )
        return given.astype(np.int64, copy=False)
