"""The map error: a seeded Gaussian field in dB with an exponential autocorrelation, and the
true map it makes of the given one (the given map itself at 0 dB)."""

import numpy as np
import pytest

from uavoran.env.scenarios import get_scenario
from uavoran.errors import UserError
from uavoran.radio.map_error import (
    MapError,
    erred_outage,
    error_field_db,
    exponential_field,
    true_map,
    world_rng,
)
from uavoran.radio.radiomap import RadioMap


def test_the_field_has_unit_variance_and_correlation_exp_minus_one_at_the_decorrelation_distance():
    cell_m, corr_m = 10.0, 50.0
    lag = int(corr_m / cell_m)
    std, corr, corr_2d = [], [], []
    for seed in range(12):
        f = exponential_field((150, 150), cell_m, corr_m, np.random.default_rng(seed))
        std.append(f.std())
        corr += [np.mean(f[:, :-lag] * f[:, lag:]), np.mean(f[:-lag] * f[lag:])]
        corr_2d.append(np.mean(f[:-3, :-4] * f[3:, 4:]))  # 3 and 4 cells: 5 cells apart too
    assert np.mean(std) == pytest.approx(1.0, abs=0.05)
    assert np.mean(corr) == pytest.approx(np.exp(-1.0), abs=0.05)
    assert np.mean(corr_2d) == pytest.approx(np.exp(-1.0), abs=0.05)  # isotropic
    assert np.mean(corr_2d) < 0.99  # and no constant field


def test_a_field_scales_with_its_std_in_db_and_is_the_same_world_for_a_seed():
    rm = get_scenario("env2").radio_map()
    e = error_field_db(rm, MapError(db=6.0))
    assert e.shape == rm.shape
    assert e.std() == pytest.approx(6.0, rel=0.1)
    np.testing.assert_array_equal(e, error_field_db(rm, MapError(db=6.0)))
    np.testing.assert_allclose(error_field_db(rm, MapError(db=3.0)), e / 2)
    assert not np.allclose(error_field_db(rm, MapError(db=6.0, seed=1)), e)
    # another city of the same seed draws another field
    assert world_rng(0, "env2").random() != world_rng(0, "base").random()


def test_a_longer_decorrelation_distance_gives_a_smoother_field():
    rng = np.random.default_rng
    rough = exponential_field((100, 100), 10.0, 20.0, rng(0))
    smooth = exponential_field((100, 100), 10.0, 200.0, rng(0))
    assert np.abs(np.diff(smooth, axis=1)).mean() < 0.5 * np.abs(np.diff(rough, axis=1)).mean()


def test_no_error_is_the_given_map_bit_for_bit():
    rm = get_scenario("env2").radio_map()
    assert true_map(rm, MapError()) is rm
    assert true_map(rm, MapError(db=0.0, corr_m=10.0, seed=5)) is rm
    np.testing.assert_array_equal(error_field_db(rm, MapError()), 0.0)


def test_the_true_map_adds_the_error_to_sinr_and_recomputes_outage_by_the_rayleigh_rule():
    rm = get_scenario("env2").radio_map()
    error = MapError(db=8.0, corr_m=80.0, seed=2)
    truth = true_map(rm, error)
    e = error_field_db(rm, error)
    np.testing.assert_allclose(truth.sinr_db, rm.sinr_db + e, atol=1e-4)
    free = ~rm.nofly
    p, q = rm.outage.astype(np.float64), truth.outage.astype(np.float64)
    np.testing.assert_allclose(q, erred_outage(p, e).astype(np.float32), atol=1e-7)
    # more SINR, less outage; less SINR, more outage
    inner = free & (p > 1e-3) & (p < 1 - 1e-3)
    assert (q[inner & (e > 0.5)] < p[inner & (e > 0.5)]).all()
    assert (q[inner & (e < -0.5)] > p[inner & (e < -0.5)]).all()
    np.testing.assert_array_equal(truth.outage[rm.nofly], rm.outage[rm.nofly])
    np.testing.assert_array_equal(truth.nofly, rm.nofly)
    assert truth.meta["map_error"] == {"db": 8.0, "corr_m": 80.0, "seed": 2}


def test_the_outage_rule_is_exact_for_rayleigh_fading():
    threshold, mean_sinr = 1.0, np.array([0.5, 2.0, 10.0])
    p = 1 - np.exp(-threshold / mean_sinr)
    e = np.array([3.0, -6.0, 10.0])
    np.testing.assert_allclose(
        erred_outage(p, e), 1 - np.exp(-threshold / (mean_sinr * 10 ** (e / 10)))
    )
    np.testing.assert_array_equal(erred_outage(np.array([0.0, 1.0]), np.array([5.0, 5.0])), [0, 1])
    np.testing.assert_allclose(erred_outage(p, np.zeros(3)), p, rtol=1e-14)  # 0 dB: no change
    # errors far beyond any radio's keep 0 and 1 and stay finite
    huge = erred_outage(np.array([0.0, 1.0, 0.5, 0.5]), np.array([-5e3, 5e3, -5e3, 5e3]))
    np.testing.assert_array_equal(huge, [0.0, 1.0, 1.0, 0.0])


def test_a_true_map_is_a_radio_map():
    rm = get_scenario("env2").radio_map()
    truth = true_map(rm, MapError(db=20.0))
    assert isinstance(truth, RadioMap) and truth.outage.min() >= 0 and truth.outage.max() <= 1


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"db": -1.0}, "map_error_db must be a finite number >= 0"),
        ({"db": float("nan")}, "map_error_db must be a finite number >= 0"),
        ({"corr_m": 0.0}, "map_error_corr_m must be a finite number > 0"),
        ({"corr_m": float("inf")}, "map_error_corr_m must be a finite number > 0"),
        ({"seed": -1}, "map_error_seed must be an integer >= 0"),
        ({"seed": 1.5}, "map_error_seed must be an integer >= 0"),
    ],
)
def test_bad_settings_are_one_line_user_errors(fields, message):
    with pytest.raises(UserError, match=message) as info:
        MapError(**fields)
    assert "\n" not in str(info.value)
