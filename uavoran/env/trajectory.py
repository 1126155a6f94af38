"""The Gymnasium environment ``uavoran/UavTrajectory-v0``."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from uavoran.env.core import EnvConfig, TrajectoryCore
from uavoran.env.presets import default_env_config


class UavTrajectoryEnv(gym.Env[np.ndarray, np.int64]):
    """A UAV O-RU flies from a launch area to the position that serves its users best,
    avoiding radio outage on the way.

    ## Action Space
    ``Discrete(4)``: 0 forward (+y), 1 backward (-y), 2 left (-x), 3 right (+x), each a move of
    ``step_m`` (default 10 m = 20 m/s * 0.5 s). A move that would leave the map or enter a
    no-fly cell (a roof at or above the UAV) is refused: the UAV stays and pays P_outbound.

    ## Observation Space
    ``observation="patch"`` (default), ``Box(8 + 2 * 11^2 = 250)`` float32: UAV position and target
    normalised to [0, 1] by the map size, the target offset ``(target - position) /
    offset_scale_m`` clipped to +-10, the same offset in steps clipped to +-1 (so the sign of
    the next useful move is explicit, also when the target is less than a step away), then one
    egocentric ``patch_cells x patch_cells`` patch per entry of ``patch_spacings_m`` (default 20
    m and 80 m): outage probability box-averaged over about the spacing and sampled every
    spacing around the UAV (row-major, y then x; outside the map and no-fly cells read 1), and,
    with ``observe_last_move``, the last move made, one-hot (4 more values).
    ``observation="position"``, ``Box(4)``: the paper's state, position and target normalised to
    [0, 1].

    ## Rewards
    Paper eq. 7 per step (``RewardConfig``): ``-P_outbound [refused] - step_penalty
    - w1 d(s', target) [km] - w2 outage(s') + P_reach [reached]``, defaults P_outbound = 1,
    no step penalty, w1 = 1 per km of Euclidean distance, w2 = 1, P_reach = 10. The distance
    may be Manhattan instead (the agent trains that way, see
    :func:`uavoran.agent.config.training_env_config`). ``reversal_penalty`` (default 0) is
    charged for a move that undoes the last one; it needs ``observe_last_move``.

    ## Starting State
    A free cell centre drawn uniformly in the launch area; M = 40 users drawn uniformly in the
    target area; the target p* is the free cell of the target area serving the most users
    (:mod:`uavoran.demand`). ``reset(options=...)`` accepts ``start_xy_m`` and ``target_xy_m``.

    ## Episode End
    Terminated when the UAV is within ``reach_tolerance_m`` (30 m) of the target; truncated
    after S_max steps (the scenario's ``max_steps``, or ``EnvConfig.max_steps``).

    ## Info
    ``outage`` (of the cell entered), ``refused``, ``reached``, ``distance_m``,
    ``distance_term_km`` (the distance the reward's distance weight applies to), ``target_xy_m``,
    ``position_xy_m``, ``steps``.

    ## Arguments
    ``gym.make("uavoran/UavTrajectory-v0", scenario="base", config=None, **overrides)``: an
    :class:`~uavoran.env.core.EnvConfig`, or its fields as keyword arguments.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's class attribute)

    def __init__(self, config: EnvConfig | None = None, **overrides: Any):
        self.config = replace(config, **overrides) if config else default_env_config(**overrides)
        self.core = TrajectoryCore(self.config, 1)
        low, high = self.core.observation_bounds()
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(4)

    @property
    def radio_map(self):
        """The scenario's :class:`~uavoran.radio.radiomap.RadioMap`."""
        return self.core.radio_map

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.core.reset_queues()
        options = options or {}
        self.core.reset(
            self.np_random, np.array([0]), options.get("start_xy_m"), options.get("target_xy_m")
        )
        return self.core.observe()[0], self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        out = self.core.step(np.array([int(action)]))
        info = self._info()
        info.update(
            outage=float(out["outage"][0]),
            refused=bool(out["refused"][0]),
            reached=bool(out["reached"][0]),
            distance_m=float(out["distance_m"][0]),
            distance_term_km=float(out["distance_term_km"][0]),
        )
        return (
            self.core.observe()[0],
            float(out["reward"][0]),
            bool(out["terminated"][0]),
            bool(out["truncated"][0]),
            info,
        )

    def _info(self) -> dict[str, Any]:
        return {
            "target_xy_m": self.core.target[0].copy(),
            "position_xy_m": self.core.pos[0].copy(),
            "steps": int(self.core.steps[0]),
        }
