"""The env with a map error: the true map's outage in the steps and rewards, the given map's
in the observations; without one, the env as it always was."""

from dataclasses import replace

import numpy as np
import pytest

from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore, map_error_of
from uavoran.env.scenarios import get_scenario
from uavoran.env.trajectory import UavTrajectoryEnv
from uavoran.errors import UserError
from uavoran.radio.map_error import MapError

ERRED = EnvConfig(map_error_db=10.0, map_error_corr_m=100.0, map_error_seed=4)


def test_without_map_error_the_true_map_is_the_given_one():
    core = TrajectoryCore(EnvConfig(), 2)
    assert core.true_maps[0] is core.given_maps[0] is core.radio_map
    assert not core.has_map_error and core.map_errors == [MapError()]
    explicit = TrajectoryCore(replace(EnvConfig(), map_error_db=0.0, map_error_seed=3), 2)
    np.testing.assert_array_equal(explicit._outage, core._outage)


def test_with_map_error_rewards_charge_the_true_outage_and_observations_show_the_given_one():
    given, erred = UavTrajectoryEnv(EnvConfig()), UavTrajectoryEnv(ERRED)
    assert erred.core.has_map_error and erred.core.given_maps[0] is erred.radio_map
    truth = erred.core.true_maps[0]
    assert not np.array_equal(truth.outage, erred.radio_map.outage)
    start, target = np.array([500.0, 500.0]), np.array([1000.0, 500.0])
    options = {"start_xy_m": start, "target_xy_m": target}
    obs_given, _ = given.reset(seed=0, options=options)
    obs_erred, _ = erred.reset(seed=0, options=options)
    np.testing.assert_array_equal(obs_erred, obs_given)  # the agent sees what it is given
    changed = 0
    for _ in range(20):
        o1, r1, *_, i1 = given.step(3)
        o2, r2, *_, i2 = erred.step(3)
        np.testing.assert_array_equal(o2, o1)
        position = i2["position_xy_m"]
        assert i2["outage"] == pytest.approx(float(truth.outage_at(position)))
        assert i1["outage"] == pytest.approx(float(erred.radio_map.outage_at(position)))
        # eq. 7 with w2 = 1: the rewards differ by exactly the outage difference
        assert r2 - r1 == pytest.approx(i1["outage"] - i2["outage"])
        changed += i1["outage"] != i2["outage"]
    assert changed > 10
    xy = np.array([[505.0, 505.0], [905.0, 705.0]])
    np.testing.assert_allclose(erred.core.given_outage_at(xy), erred.radio_map.outage_at(xy))
    np.testing.assert_allclose(erred.core.outage_at(xy), truth.outage_at(xy))


def test_the_error_is_the_same_world_in_every_core_of_a_seed():
    a, b = TrajectoryCore(ERRED, 1), TrajectoryCore(ERRED, 3)
    np.testing.assert_array_equal(a._outage, b._outage)
    other = TrajectoryCore(replace(ERRED, map_error_seed=5), 1)
    assert not np.array_equal(other._outage, a._outage)


def test_a_pool_of_cities_gets_one_independent_field_per_city():
    core = TrajectoryCore(EnvConfig(scenario="generated-2", map_error_db=6.0), 2)
    (a, b), (ga, gb) = core.true_maps, core.given_maps
    assert a.meta["map_error"] == b.meta["map_error"] == {"db": 6.0, "corr_m": 50.0, "seed": 0}
    da = a.sinr_db - ga.sinr_db
    db = b.sinr_db - gb.sinr_db
    ny, nx = min(da.shape[0], db.shape[0]), min(da.shape[1], db.shape[1])
    assert abs(np.corrcoef(da[:ny, :nx].ravel(), db[:ny, :nx].ravel())[0, 1]) < 0.2


def test_an_env_setting_wins_over_the_scenarios_and_none_takes_it():
    scenario = replace(get_scenario("env2"), map_error=MapError(db=4.0, corr_m=30.0, seed=9))
    assert map_error_of(EnvConfig(), scenario) == MapError(4.0, 30.0, 9)
    assert map_error_of(EnvConfig(map_error_db=0.0), scenario) == MapError(0.0, 30.0, 9)
    assert map_error_of(EnvConfig(map_error_corr_m=70.0), scenario) == MapError(4.0, 70.0, 9)
    assert map_error_of(EnvConfig(), get_scenario("env2")) == MapError()


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"map_error_db": -3.0}, "map_error_db must be a finite number >= 0"),
        ({"map_error_db": float("inf")}, "map_error_db must be a finite number >= 0"),
        ({"map_error_corr_m": 0.0}, "map_error_corr_m must be a finite number > 0"),
        ({"map_error_corr_m": -5.0}, "map_error_corr_m must be a finite number > 0"),
        ({"map_error_seed": -1}, "map_error_seed must be an integer >= 0"),
    ],
)
def test_bad_env_settings_are_refused_before_any_work(fields, message):
    with pytest.raises(UserError, match=message):
        EnvConfig(**fields)
