import numpy as np
import pytest

from uavoran.demand import best_candidates, identify_target
from uavoran.errors import UserError
from uavoran.link import AirToGroundLink, DemandConfig


def test_sinr_falls_with_distance_and_radius_is_the_threshold_crossing():
    link = AirToGroundLink()
    d = np.linspace(0, 2000, 401)
    sinr = link.sinr_db(d, 100.0)
    assert np.all(np.diff(sinr) < 0)
    r = link.service_radius_m(100.0, 15.0)
    assert link.sinr_db(np.array(r - 0.01), 100.0) >= 15.0 > link.sinr_db(np.array(r + 0.01), 100.0)
    assert link.service_radius_m(100.0, 200.0) == 0.0


def test_below_the_uav_the_link_is_free_space_plus_los_excess():
    link = AirToGroundLink(interference_dbm=None)
    dz = 100.0 - 1.5
    fspl = 20 * np.log10(4 * np.pi * dz * 2e9 / 299_792_458.0)
    p_los = 1 / (1 + 9.61 * np.exp(-0.16 * (90 - 9.61)))
    expected = 20 - (fspl + p_los * 1 + (1 - p_los) * 20) - (-174 + 70 + 9)
    assert link.sinr_db(np.array(0.0), 100.0) == pytest.approx(expected)


def test_the_candidate_serving_most_users_wins():
    # two clusters: 3 users at x = 0, 5 users at x = 1000; candidates at the clusters and between
    users = np.array([[0, 0]] * 3 + [[1000, 0]] * 5, dtype=float)
    cand = np.array([[0.0, 0.0], [500.0, 0.0], [1000.0, 0.0]])
    res = identify_target(users, cand, 100.0, DemandConfig(sinr_threshold_db=15.0))
    np.testing.assert_array_equal(res.target_xy_m, [1000.0, 0.0])
    assert res.served_users == 5 and res.served_fraction == pytest.approx(5 / 8)
    assert res.candidate_index == 2 and len(res.user_sinr_db) == 8


def test_ties_go_to_the_candidate_closest_to_all_users_then_lowest_index():
    users = np.array([[0.0, 0.0], [100.0, 0.0]])
    cand = np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]])  # all serve both users
    best, served = best_candidates(users[None], cand, 500.0)
    assert best[0] == 1 and served[0] == 2
    best, _ = best_candidates(users[None], cand[[0, 2]], 500.0)
    assert best[0] == 0


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(0)
    users = rng.uniform(0, 500, (16, 40, 2))
    cand = rng.uniform(0, 500, (300, 2))
    best, served = best_candidates(users, cand, 200.0)
    for b in range(16):
        d = np.linalg.norm(users[b][None] - cand[:, None], axis=-1)
        counts = (d <= 200.0).sum(axis=1)
        top = np.flatnonzero(counts == counts.max())
        expected = top[np.argmin((d[top] ** 2).mean(axis=1))]
        assert best[b] == expected and served[b] == counts.max()


def test_bad_input():
    with pytest.raises(UserError, match="users"):
        identify_target(np.zeros((0, 2)), np.zeros((3, 2)), 100.0)
    with pytest.raises(UserError, match="candidate"):
        identify_target(np.zeros((3, 2)), np.zeros((0, 2)), 100.0)
