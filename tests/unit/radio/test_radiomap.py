import numpy as np
import pytest

from uavoran.errors import UserError
from uavoran.radio.conversion import fill_gaps_median, rescale_grid, sinr_to_outage
from uavoran.radio.radiomap import RadioMap


def make_map(**kw) -> RadioMap:
    rng = np.random.default_rng(0)
    args = dict(
        sinr_db=rng.normal(0, 5, (4, 6)),
        outage=rng.random((4, 6)),
        cell_size_m=10.0,
        origin_m=(-5.0, 15.0),
        altitude_m=80.0,
        name="m",
        meta={"source": "test", "sites_m": [[1.0, 2.0, 25.0]]},
        building_height_m=rng.uniform(0, 120, (4, 6)),
    )
    args.update(kw)
    return RadioMap(**args)


def test_npz_round_trip_is_lossless(tmp_path):
    rm = make_map()
    loaded = RadioMap.load(rm.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(loaded.sinr_db, rm.sinr_db)
    np.testing.assert_array_equal(loaded.outage, rm.outage)
    np.testing.assert_array_equal(loaded.building_height_m, rm.building_height_m)
    assert (loaded.cell_size_m, loaded.origin_m, loaded.altitude_m, loaded.name) == (
        10.0,
        (-5.0, 15.0),
        80.0,
        "m",
    )
    assert loaded.meta == rm.meta


def test_round_trip_without_height_map(tmp_path):
    rm = make_map(building_height_m=None)
    loaded = RadioMap.load(rm.save(tmp_path / "m"))
    assert loaded.building_height_m is None and not loaded.nofly.any()


def test_geometry_cells_and_nofly():
    rm = make_map()
    assert rm.shape == (4, 6) and rm.size_m == (60.0, 40.0)
    assert rm.extent_m == (-5.0, 55.0, 15.0, 55.0)
    np.testing.assert_array_equal(rm.to_cell(np.array([0.0, 20.0])), [0, 0])
    np.testing.assert_array_equal(rm.to_cell(np.array([54.9, 54.9])), [3, 5])
    np.testing.assert_allclose(rm.to_xy(np.array([3, 5])), [50.0, 50.0])
    assert rm.contains(np.array([[0.0, 20.0], [56.0, 20.0]])).tolist() == [True, False]
    np.testing.assert_array_equal(rm.nofly, rm.building_height_m >= 80.0)


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"outage": np.full((4, 6), 1.5)}, "outage"),
        ({"outage": np.zeros((3, 6))}, "same shape"),
        ({"cell_size_m": 0.0}, "cell_size_m"),
        ({"building_height_m": np.zeros((2, 2))}, "building_height_m"),
    ],
)
def test_invalid_maps_are_refused(kw, message):
    with pytest.raises(UserError, match=message):
        make_map(**kw)


def test_load_errors_are_clear(tmp_path):
    with pytest.raises(UserError, match="not found"):
        RadioMap.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(UserError, match="not a readable"):
        RadioMap.load(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(UserError, match="missing"):
        RadioMap.load(other)


def test_fill_gaps_and_rescale():
    v = np.array([[1.0, np.nan], [3.0, 10.0]])
    np.testing.assert_array_equal(fill_gaps_median(v), [[1.0, 3.0], [3.0, 10.0]])
    assert rescale_grid(np.ones((3, 4)), (6, 8)).shape == (6, 8)
    with pytest.raises(ValueError):
        fill_gaps_median(np.full(3, np.nan))


def test_sinr_to_outage_rayleigh_and_rician_against_monte_carlo():
    rng = np.random.default_rng(1)
    sinr_db = np.array([-5.0, 0.0, 5.0, 12.0])
    h = np.abs((rng.standard_normal(200_000) + 1j * rng.standard_normal(200_000)) / np.sqrt(2)) ** 2
    mc = (10 ** (sinr_db[:, None] / 10) * h < 1.0).mean(axis=1)
    np.testing.assert_allclose(sinr_to_outage(sinr_db), mc, atol=4e-3)
    k = 10**1.5
    z = (rng.standard_normal(200_000) + 1j * rng.standard_normal(200_000)) / np.sqrt(2)
    hr = np.abs(np.sqrt(k / (k + 1)) + np.sqrt(1 / (k + 1)) * z) ** 2
    mc_r = (10 ** (sinr_db[:, None] / 10) * hr < 1.0).mean(axis=1)
    np.testing.assert_allclose(sinr_to_outage(sinr_db, k_factor_db=15.0), mc_r, atol=4e-3)
