"""A core given other maps than the scenario's (a twin's fused map): the UAV observes and
plans on those, while the truth, and so the outage charged and the oracle, still derives
from the scenario's map; maps off the city's grid are refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uavoran.agent.evaluation import EvaluationSet
from uavoran.env.core import TrajectoryCore
from uavoran.env.presets import training_env_config
from uavoran.errors import UserError


def test_the_map_given_is_seen_and_the_truth_stays_the_scenarios() -> None:
    env = replace(training_env_config("env2"), map_error_db=6.0, map_error_seed=1)
    plain = TrajectoryCore(env, 2)
    prediction, truth = plain.given_maps[0], plain.true_maps[0]
    better = replace(prediction, sinr_db=truth.sinr_db, outage=truth.outage)  # a perfect twin
    core = TrajectoryCore(env, 2, [better])
    assert core.given_maps[0] is better and core.radio_map is better
    np.testing.assert_array_equal(core.true_maps[0].outage, truth.outage)
    assert core.has_map_error
    xy = np.array([[500.0, 500.0], [1200.0, 900.0]])
    np.testing.assert_allclose(core.given_outage_at(xy), better.outage[tuple(better.to_cell(xy).T)])
    # planned on the truth itself, the planner on the map given flies the oracle's optimum
    exact = EvaluationSet(env, 12, 5, given_maps=[better]).given_map_baseline()
    assert exact.optimality_gap == pytest.approx(0.0, abs=1e-9)
    on_prediction = EvaluationSet(env, 12, 5).given_map_baseline()
    assert on_prediction.optimality_gap > 0.01


def test_even_without_a_map_error_a_map_given_apart_is_not_the_truth() -> None:
    env = training_env_config("env2")
    prediction = TrajectoryCore(env, 1).given_maps[0]
    shifted = replace(prediction, sinr_db=prediction.sinr_db + 1.0)
    core = TrajectoryCore(env, 1, [shifted])
    assert core.has_map_error and core.true_maps[0] is not shifted


@pytest.mark.parametrize("spoil", ["shape", "nofly", "count"])
def test_maps_off_the_citys_grid_are_refused(spoil: str) -> None:
    env = training_env_config("env2")
    prediction = TrajectoryCore(env, 1).given_maps[0]
    if spoil == "shape":
        heights = prediction.building_height_m
        cut = {"building_height_m": None if heights is None else heights[1:]}
        maps = [
            replace(prediction, sinr_db=prediction.sinr_db[1:], outage=prediction.outage[1:], **cut)
        ]
    elif spoil == "nofly":
        flipped = np.where(prediction.nofly, 0.0, 1e4)  # every no-fly cell free, and back
        maps = [replace(prediction, building_height_m=flipped)]
    else:
        maps = [prediction, prediction]
    with pytest.raises(UserError, match="one per city"):
        TrajectoryCore(env, 1, maps)
