"""Generated cities, pools of cities, and the egocentric observation."""

import dataclasses

import numpy as np
import pytest

from uavoran.env.core import TrajectoryCore
from uavoran.env.generated import HELD_OUT, PRETRAIN_CITIES, generated_city, pool_names
from uavoran.env.presets import training_env_config
from uavoran.env.scenarios import SCENARIOS, get_scenario
from uavoran.errors import UserError


def test_generated_cities_vary_and_are_reproducible():
    specs = [generated_city(seed) for seed in range(PRETRAIN_CITIES)]
    assert generated_city(7) == specs[7]
    sizes = {spec.city.size_m for spec, _ in specs}
    assert min(sizes) >= 1000.0 and max(sizes) <= 3000.0 and len(sizes) >= 5
    assert len({spec.city.built_up_ratio for spec, _ in specs}) > 0.9 * PRETRAIN_CITIES
    assert len({len(spec.sites.positions_m) for spec, _ in specs}) >= 4
    for spec, areas in specs:
        size = spec.city.size_m
        for x0, x1, y0, y1 in (areas["launch"], areas["target"]):
            assert 0.0 < x0 < x1 < size and 0.0 < y0 < y1 < size
        launch, target = areas["launch"], areas["target"]
        apart = (
            abs((launch[0] + launch[1]) - (target[0] + target[1])) / 2
            + abs((launch[2] + launch[3]) - (target[2] + target[3])) / 2
        )
        assert apart >= 0.6 * size
    corners = {(a["launch"][0] < 500, a["launch"][2] < 500) for _, a in specs}
    assert len(corners) == 4  # launch areas in every quadrant


def test_no_held_out_city_enters_pretraining():
    pool = pool_names("generated")
    assert len(pool) == PRETRAIN_CITIES and not set(pool) & set(SCENARIOS)
    assert set(HELD_OUT) >= {"env1", "env2", "munich", "etoile"}
    named = [s.simulated for s in SCENARIOS.values() if s.simulated is not None]
    for name in pool:
        scenario = get_scenario(name)
        assert scenario.simulated not in named
        assert scenario.seed not in {s.seed for s in SCENARIOS.values()}


def test_a_generated_city_is_a_scenario():
    scenario = get_scenario("gen-2")
    rm = scenario.radio_map()
    assert rm.cell_size_m == 10.0 and rm.shape[0] == round(scenario.simulated.city.size_m / 10) + 1
    with pytest.raises(UserError, match="gen-<seed>"):
        get_scenario("gen-x")


def test_a_pool_flies_every_city_and_observes_each_as_alone():
    config = training_env_config("generated-3", "egocentric")
    pool = TrajectoryCore(config, 60)
    pool.reset(np.random.default_rng(0), np.arange(60))
    assert set(pool.city.tolist()) == {0, 1, 2}
    for c in range(3):
        alone = TrajectoryCore(dataclasses.replace(config, scenario=f"gen-{c}"), 1)
        i = int(np.flatnonzero(pool.city == c)[0])
        alone.reset(np.random.default_rng(0), np.arange(1), pool.pos[i], pool.target[i])
        np.testing.assert_array_equal(pool.observe([i]), alone.observe())
        assert pool.free(pool.pos[[i]], pool.city[[i]]).all()
    out = pool.step(np.zeros(60, dtype=np.int64))
    assert out["outage"].shape == (60,)


def test_the_egocentric_observation_is_the_patch_one_without_positions():
    ego = TrajectoryCore(training_env_config("base", "egocentric"), 5)
    patch = TrajectoryCore(
        dataclasses.replace(training_env_config("base", "egocentric"), observation="patch"), 5
    )
    ego.reset(np.random.default_rng(3), np.arange(5))
    patch.reset(np.random.default_rng(3), np.arange(5))
    np.testing.assert_array_equal(ego.observe(), patch.observe()[:, 4:])
    _, high = ego.observation_bounds()
    assert ego.observe().shape == (5, ego.obs_dim) and (ego.observe() <= high).all()
