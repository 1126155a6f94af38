import numpy as np
import pytest

from uavoran.radio.antenna import ArrayConfig, array_gain_db, element_gain_db
from uavoran.radio.channel import (
    ChannelConfig,
    SiteLayout,
    fading_power_gains,
    mean_received_power_w,
    outage_probability,
)
from uavoran.radio.city import CityConfig, generate_buildings, line_of_sight, rasterize_heights
from uavoran.radio.pathloss import thermal_noise_dbm, uma_av_los_db, uma_av_nlos_db
from uavoran.radio.simulated import SimulatedCity, simulate_radiomap


def test_element_pattern_3gpp():
    cfg = ArrayConfig()
    assert element_gain_db(np.array(90.0), np.array(0.0), cfg) == pytest.approx(8.0)
    # 3 dB down at half the beamwidth in each plane
    assert element_gain_db(np.array(90.0), np.array(32.5), cfg) == pytest.approx(5.0)
    assert element_gain_db(np.array(122.5), np.array(0.0), cfg) == pytest.approx(5.0)
    # floor at G_max - A_m
    assert element_gain_db(np.array(0.0), np.array(180.0), cfg) == pytest.approx(-22.0)


def test_array_gain_peaks_at_the_tilt_with_n_times_the_element():
    cfg = ArrayConfig()
    theta = np.linspace(0, 180, 3601)
    gain = array_gain_db(theta, np.zeros_like(theta), cfg)
    # the peak of element x array factor sits between tilt (100) and element peak (90)
    assert 90.0 <= theta[np.argmax(gain)] <= 100.0
    at_tilt = array_gain_db(np.array(100.0), np.array(0.0), cfg)
    expected = element_gain_db(np.array(100.0), np.array(0.0), cfg) + 10 * np.log10(8)
    assert at_tilt == pytest.approx(expected)


def test_tr36777_path_loss_values():
    assert uma_av_los_db(np.array(1000.0), 2.0) == pytest.approx(28 + 66 + 20 * np.log10(2))
    nlos = -17.5 + (46 - 7 * np.log10(100)) * 3 + 20 * np.log10(40 * np.pi * 2 / 3)
    assert uma_av_nlos_db(np.array(1000.0), 100.0, 2.0) == pytest.approx(nlos)
    assert thermal_noise_dbm(10e6, 9.0) == pytest.approx(-95.0)


def test_line_of_sight_against_hand_built_heights():
    height = np.zeros((10, 10))
    height[:, 5] = 60.0  # a wall across x = 50..60 m (10 m cells, origin 0)
    sites = np.array([[5.0, 50.0, 25.0]])
    points = np.array([[95.0, 50.0, 30.0], [95.0, 50.0, 200.0], [45.0, 50.0, 30.0]])
    los = line_of_sight(height, (0.0, 0.0), 10.0, points, sites)
    assert los[:, 0].tolist() == [False, True, True]
    # SNARM's footprint rule blocks every link crossing the wall, however high the UAV
    snarm = line_of_sight(height, (0.0, 0.0), 10.0, points, sites, model="snarm")
    assert snarm[:, 0].tolist() == [False, False, True]


def test_building_layout_follows_the_itu_statistics():
    city = CityConfig()
    b = generate_buildings(city, np.random.default_rng(0))
    assert len(b.heights_m) == 1200
    assert b.side_m == pytest.approx(np.sqrt(0.3 * 2000**2 / 1200))
    assert b.heights_m.max() <= 90.0
    xs = np.arange(201) * 10.0
    h = rasterize_heights(b, xs, xs)
    assert 0.2 < (h > 0).mean() < 0.4  # close to alpha = 0.3 built-up ratio
    roads = h[:, (xs > 653.4) & (xs < 673.3)]
    assert not roads.any()  # the road between the first two blocks is open


def test_outage_kernel_matches_independent_monte_carlo():
    """The fused common-random-number kernel vs. a plain per-point numpy Monte Carlo."""
    rng = np.random.default_rng(3)
    power = rng.exponential(1.0, (5, 6)) * np.array([8, 1, 1, 0.5, 0.3, 0.2])
    los = rng.random((5, 6)) < 0.5
    rician, rayleigh = fading_power_gains(20000, 6, 15.0, np.random.default_rng(4))
    outage, best = outage_probability(power, los, rician, rayleigh, 0.0)
    for p in range(5):
        r2, y2 = fading_power_gains(20000, 6, 15.0, np.random.default_rng(100 + p))
        inst = power[p] * np.where(los[p], r2, y2)
        sir = inst / (inst.sum(axis=1, keepdims=True) - inst)
        per_sector = (sir < 1.0).mean(axis=0)
        assert outage[p] == pytest.approx(per_sector.min(), abs=0.015)
        assert per_sector[best[p]] == pytest.approx(per_sector.min(), abs=0.015)


def test_noise_raises_outage():
    power = np.array([[1e-9, 1e-10]])
    los = np.array([[True, False]])
    rician, rayleigh = fading_power_gains(2000, 2, 15.0, np.random.default_rng(0))
    quiet, _ = outage_probability(power, los, rician, rayleigh, 0.0, noise_w=0.0)
    noisy, _ = outage_probability(power, los, rician, rayleigh, 0.0, noise_w=2e-9)
    assert noisy[0] > quiet[0]


def test_received_power_uses_the_sector_facing_the_uav():
    layout = SiteLayout(positions_m=((0.0, 0.0),))
    pts = np.array([[500.0, 0.0, 100.0], [-250.0, 433.0, 100.0]])  # azimuth 0 and 120 deg
    p = mean_received_power_w(
        pts, layout.sites_xyz_m(), np.ones((2, 1), bool), layout, ChannelConfig()
    )
    assert np.argmax(p[0]) == 1 and np.argmax(p[1]) == 2


@pytest.mark.slow
def test_snarm_reference_statistics():
    """SNARM's published model (its footprint LoS rule) gives, over random cities, mean outage
    0.32-0.33, P(outage < 0.5) 0.69-0.72, median 0.29-0.32, p10 0.00-0.01, p90 0.67-0.69 at
    800 random points. Ours must land within a few hundredths."""
    rng = np.random.default_rng(7)
    stats = []
    for seed in range(3):
        rm = simulate_radiomap(SimulatedCity(los_model="snarm"), seed)
        idx = rng.integers(0, 201, (800, 2))
        o = rm.outage[idx[:, 0], idx[:, 1]]
        stats.append([o.mean(), (o < 0.5).mean(), np.median(o), *np.percentile(o, [10, 90])])
    mean, cover, median, p10, p90 = np.mean(stats, axis=0)
    assert mean == pytest.approx(0.325, abs=0.03)
    assert cover == pytest.approx(0.705, abs=0.03)
    assert median == pytest.approx(0.305, abs=0.04)
    assert p10 == pytest.approx(0.005, abs=0.02)
    assert p90 == pytest.approx(0.68, abs=0.03)


@pytest.mark.slow
def test_geometric_los_city_is_reproducible_and_has_more_los():
    a = simulate_radiomap(SimulatedCity(), 5)
    b = simulate_radiomap(SimulatedCity(), 5)
    c = simulate_radiomap(SimulatedCity(los_model="snarm"), 5)
    np.testing.assert_array_equal(a.outage, b.outage)
    assert a.meta["los_fraction"] > c.meta["los_fraction"]
    assert a.shape == (201, 201) and a.outage.min() >= 0 and a.outage.max() <= 1
