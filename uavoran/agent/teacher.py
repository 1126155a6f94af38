"""The exact teacher: the optimal Q of the training reward in a city, for one target.

The environment's step, written as a lattice MDP (:mod:`uavoran.model.propagation`): entering
node ``y`` pays ``scale * (-step_penalty - outage_weight * outage(y) - distance_weight *
d(y, target) [km] + reach_bonus [y reached])``; a refused move pays ``scale * outbound_penalty``
more and stays; entering a goal node ends the flight. The reversal penalty is not in the
values (no optimal flight undoes a move); :func:`label` charges it to the move that would.
Solved exactly per (city, target) in numba, so any state a student visits has its label.
"""

from __future__ import annotations

import numpy as np

from uavoran.env.config import EnvConfig
from uavoran.env.rasters import LatticeRaster
from uavoran.lattice import REVERSE
from uavoran.model.propagation import propagate, q_maps


def reward_map(
    raster: LatticeRaster, target_xy_m: np.ndarray, env: EnvConfig, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """The training reward of entering each node ``(H, W)`` and its goal nodes ``(H, W)``."""
    rw = env.reward
    distance_km = raster.target_distance_m(target_xy_m, rw.distance_metric) / 1000.0
    goal = raster.goal(target_xy_m, env.reach_tolerance_m)
    reward = (
        -(rw.step_penalty + rw.outage_weight * raster.outage.astype(np.float64))
        - rw.distance_weight * distance_km
        + rw.reach_bonus * goal
    )
    return scale * reward, goal


def exact_q(
    raster: LatticeRaster, target_xy_m: np.ndarray, env: EnvConfig, gamma: float, scale: float
) -> np.ndarray:
    """The optimal Q ``(4, H, W)`` float32 of the training reward (times ``scale``) on
    ``raster`` for one target; meaningless at goal and no-fly nodes."""
    import torch

    reward, goal = reward_map(raster, target_xy_m, env, scale)
    free = ~raster.nofly
    cont = np.where(goal, 0.0, gamma)
    refuse = scale * env.reward.outbound_penalty
    value = propagate(reward, cont, free, refuse, gamma)
    r, c, f, v = (torch.from_numpy(a) for a in (reward, cont, free, value))
    q = q_maps(r, c, f, v, refuse=refuse, gamma=gamma)
    return q.numpy().astype(np.float32)


def label(
    q: np.ndarray, nodes: np.ndarray, last_move: np.ndarray, env: EnvConfig, scale: float
) -> np.ndarray:
    """Labels ``(n, 4)`` at nodes ``(n, 2)`` as ``(b, a)``: the exact Q, with the reversal
    penalty charged to the move that undoes ``last_move`` (-1: none yet)."""
    out = q[:, nodes[:, 0], nodes[:, 1]].T.copy()
    has = last_move >= 0
    out[np.flatnonzero(has), REVERSE[last_move[has]]] -= scale * env.reward.reversal_penalty
    return out
