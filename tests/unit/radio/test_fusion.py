"""The twin's fusion on fields with a known answer: one observed cell (the closed form), the
exact dense kriging on a small grid, a field drawn from the prior and measured through
Rayleigh fading along flight lines, and the measured layer's statistics."""

from __future__ import annotations

import numpy as np
import pytest

from uavoran.radio.fusion import (
    RAYLEIGH_DB_MEAN,
    RAYLEIGH_DB_STD,
    MeasuredLayer,
    fuse,
    measure,
    residuals_db,
)
from uavoran.radio.map_error import exponential_field
from uavoran.radio.radiomap import RadioMap

SIGMA_DB, CORR_M, CELL_M = 6.0, 50.0, 10.0


def _flat_map(n: int) -> RadioMap:
    return RadioMap(np.full((n, n), 10.0), np.full((n, n), 0.2), CELL_M, name="flat")


def test_the_rayleigh_fading_constants_are_those_of_10_log10_of_an_exponential() -> None:
    draws = 10 * np.log10(np.random.default_rng(0).exponential(size=2_000_000))
    assert draws.mean() == pytest.approx(RAYLEIGH_DB_MEAN, abs=0.01)
    assert draws.std() == pytest.approx(RAYLEIGH_DB_STD, abs=0.01)


def test_a_measurement_is_in_outage_as_often_as_the_true_map_says() -> None:
    rng = np.random.default_rng(5)
    n = 400_000
    sinr, outage = measure(np.full(n, 12.0), np.full(n, 0.3), rng)
    assert outage.mean() == pytest.approx(0.3, abs=0.003)
    assert (sinr - 12.0).mean() == pytest.approx(RAYLEIGH_DB_MEAN, abs=0.03)
    assert (sinr[outage] < sinr[~outage].min()).all()  # the same draw: outage is low SINR
    never, always = (measure(np.zeros(100), np.full(100, p), rng)[1] for p in (0.0, 1.0))
    assert not never.any() and always.all()


def test_no_sample_leaves_the_given_map_and_the_prior_uncertainty() -> None:
    given = _flat_map(20)
    fused = fuse(given, MeasuredLayer.empty(given.shape), SIGMA_DB, CORR_M)
    np.testing.assert_array_equal(fused.radio_map.sinr_db, given.sinr_db)
    np.testing.assert_array_equal(fused.radio_map.outage, given.outage)
    assert (fused.std_db == SIGMA_DB).all() and fused.cells_observed == 0


def test_one_observed_cell_gives_the_closed_form() -> None:
    given = _flat_map(41)
    layer = MeasuredLayer.empty(given.shape)
    layer.add(np.array([[20, 20]] * 4), np.array([1.0, 2.0, 4.0, 5.0]))  # mean 3 dB
    fused = fuse(given, layer, SIGMA_DB, CORR_M)
    noise = RAYLEIGH_DB_STD**2 / 4
    gain = SIGMA_DB**2 / (SIGMA_DB**2 + noise)
    iy, ix = np.mgrid[0:41, 0:41]
    distance_m = np.hypot(iy - 20, ix - 20) * CELL_M
    np.testing.assert_allclose(fused.error_db, 3.0 * gain * np.exp(-distance_m / CORR_M), atol=1e-9)
    assert fused.std_db[20, 20] == pytest.approx(np.sqrt(SIGMA_DB**2 * (1 - gain)))
    assert fused.std_db[0, 0] == SIGMA_DB  # beyond 3 decorrelation distances: the prior
    np.testing.assert_allclose(fused.radio_map.sinr_db, 10.0 + fused.error_db, atol=1e-5)
    assert fused.radio_map.outage[20, 20] < 0.2  # a SINR found higher: less outage


def test_the_mean_and_the_uncertainty_are_exact_kriging_on_a_small_grid() -> None:
    n, rng = 10, np.random.default_rng(1)
    given = _flat_map(n)
    layer = MeasuredLayer.empty(given.shape)
    cells = rng.integers(0, n, size=(40, 2))
    layer.add(cells, rng.normal(0.0, 6.0, size=40))
    fused = fuse(given, layer, SIGMA_DB, CORR_M)
    observed = np.argwhere(layer.count > 0)
    grid = np.argwhere(np.ones((n, n), bool))

    def cov(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1) * CELL_M
        return SIGMA_DB**2 * np.exp(-d / CORR_M)

    noise = RAYLEIGH_DB_STD**2 / layer.count[tuple(observed.T)]
    system = cov(observed, observed) + np.diag(noise)
    rbar = layer.mean_db()[tuple(observed.T)]
    cross = cov(grid, observed)
    mean = cross @ np.linalg.solve(system, rbar)
    variance = SIGMA_DB**2 - np.einsum("ij,ji->i", cross, np.linalg.solve(system, cross.T))
    np.testing.assert_allclose(fused.error_db.ravel(), mean, atol=1e-4)
    # 12 neighbours of the observed cells at most: the local deviation is at least the exact one
    assert len(observed) > 12
    assert (fused.std_db.ravel() >= np.sqrt(variance) - 1e-9).all()
    assert (fused.std_db < SIGMA_DB).all()


def test_flights_through_a_field_drawn_from_the_prior_recover_it_where_they_flew() -> None:
    n, rng = 120, np.random.default_rng(7)
    given = _flat_map(n)
    truth = SIGMA_DB * exponential_field(given.shape, CELL_M, CORR_M, rng)
    layer = MeasuredLayer.empty(given.shape)
    for _flight in range(30):  # straight flights between random points, one sample per cell
        a, b = rng.uniform(0, n - 1, size=(2, 2))
        t = np.linspace(0.0, 1.0, int(np.abs(b - a).max()) + 1)[:, None]
        cells = np.unique(np.rint(a + t * (b - a)).astype(int), axis=0)
        fading = 10 * np.log10(rng.exponential(size=len(cells)))
        measured = given.sinr_db[tuple(cells.T)] + truth[tuple(cells.T)] + fading
        layer.add(cells, residuals_db(measured, given.sinr_db[tuple(cells.T)], RAYLEIGH_DB_MEAN))
    fused = fuse(given, layer, SIGMA_DB, CORR_M)
    flown = layer.count > 0
    rmse_given = np.sqrt(np.mean(truth[flown] ** 2))
    rmse_fused = np.sqrt(np.mean((fused.error_db - truth)[flown] ** 2))
    assert rmse_fused < 0.6 * rmse_given, (rmse_fused, rmse_given)
    z = (fused.error_db - truth)[flown] / fused.std_db[flown]
    assert 0.5 < z.std() < 1.2  # the uncertainty stated is about the error made
    assert fused.std_db[flown].mean() < 0.7 * SIGMA_DB


def test_layers_merge_to_the_layer_of_all_samples_in_any_order() -> None:
    rng = np.random.default_rng(3)
    cells, values = rng.integers(0, 8, size=(100, 2)), rng.normal(size=100)
    whole, first, second = (MeasuredLayer.empty((8, 8)) for _ in range(3))
    whole.add(cells, values)
    first.add(cells[60:], values[60:])
    second.add(cells[:60], values[:60])
    merged = first.merged(second)
    np.testing.assert_array_equal(merged.count, whole.count)
    np.testing.assert_allclose(merged.sum_db, whole.sum_db)
    np.testing.assert_allclose(merged.sum_sq_db2, whole.sum_sq_db2)
    assert merged.samples == 100


@pytest.mark.parametrize(
    ("cells", "values", "message"),
    [
        ([[0, 8]], [1.0], "outside the 8 x 8 grid"),
        ([[0, 0]], [np.nan], "finite"),
        ([[0, 0], [1, 1]], [1.0], "2 cells and 1 residuals"),
    ],
)
def test_a_bad_sample_is_refused_and_changes_nothing(cells, values, message) -> None:
    layer = MeasuredLayer.empty((8, 8))
    with pytest.raises(ValueError, match=message):
        layer.add(np.array(cells), np.array(values))
    assert layer.samples == 0


def test_residuals_of_zero_estimate_no_error() -> None:
    given = _flat_map(10)
    layer = MeasuredLayer.empty(given.shape)
    layer.add(np.array([[2, 2], [5, 5]]), np.zeros(2))
    fused = fuse(given, layer, SIGMA_DB, CORR_M)
    assert (fused.error_db == 0).all() and fused.cg_iterations == 0
    assert fused.std_db[2, 2] < SIGMA_DB  # measured there all the same
