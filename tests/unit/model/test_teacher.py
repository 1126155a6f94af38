"""The exact teacher: its Q is the training reward's, as the environment's own step pays it."""

from __future__ import annotations

import numpy as np

from uavoran.agent.teacher import exact_q, label
from uavoran.env.core import TrajectoryCore
from uavoran.env.presets import training_env_config
from uavoran.env.rasters import LatticeRaster
from uavoran.env.scenarios import get_scenario
from uavoran.lattice import REVERSE
from uavoran.planner import Planner

GAMMA, SCALE = 0.99, 0.1


def test_exact_q_satisfies_the_bellman_equation_of_the_env_step() -> None:
    env = training_env_config("base")
    radio_map = get_scenario("base").radio_map()
    planner = Planner(radio_map, step_m=env.step_m)
    xs, ys = radio_map.cell_centers_m()
    start = np.array([xs[3], ys[4]])
    target = np.array([xs[70], ys[60]])
    raster = LatticeRaster.through(planner, start)
    q = exact_q(raster, target, env, GAMMA, SCALE)
    value = q.max(axis=0)
    goal = raster.goal(target, env.reach_tolerance_m)
    rng = np.random.default_rng(0)
    cells = np.argwhere(~raster.nofly & ~goal)
    picks = cells[rng.choice(len(cells), size=300, replace=False)]
    node_x, node_y = raster.node_xy_m()
    pos = np.stack([node_x[picks[:, 1]], node_y[picks[:, 0]]], axis=1)
    core = TrajectoryCore(env, len(picks))
    for action in range(4):
        core.reset(rng, np.arange(len(picks)), pos, target)
        out = core.step(np.full(len(picks), action))
        nxt = raster.nodes(core.pos)
        future = np.where(out["terminated"], 0.0, GAMMA * value[nxt[:, 0], nxt[:, 1]])
        expected = SCALE * out["reward"] + future
        np.testing.assert_allclose(q[action, picks[:, 0], picks[:, 1]], expected, atol=2e-4)


def test_label_charges_the_reversal_to_the_move_that_undoes_the_last() -> None:
    env = training_env_config("base")
    q = np.zeros((4, 3, 3), dtype=np.float32)
    nodes = np.array([[1, 1], [1, 1]])
    out = label(q, nodes, np.array([-1, 0]), env, SCALE)
    assert np.all(out[0] == 0.0)
    penalty = -SCALE * env.reward.reversal_penalty
    assert out[1, REVERSE[0]] == np.float32(penalty) and penalty < 0
    assert np.count_nonzero(out[1]) == 1
