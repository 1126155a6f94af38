import numpy as np
import pytest

from uavoran.agent.replay import (
    NStepCollector,
    ReplayBuffer,
    Transitions,
)

G = 0.9


def obs(v: float, n_envs: int = 1) -> np.ndarray:
    return np.full((n_envs, 2), v, dtype=np.float32)


def push(c, o, a, r, nxt, term=False, trunc=False, explored=None):
    return c.push(
        obs(o),
        np.array([a]),
        np.array([r]),
        obs(nxt),
        np.array([term]),
        np.array([trunc]),
        None if explored is None else np.array([explored]),
    )


def test_full_window_bootstraps_with_gamma_n():
    c = NStepCollector(1, 2, n_step=3, gamma=G)
    assert len(push(c, 0, 0, 1.0, 1)) == 0
    assert len(push(c, 1, 1, 2.0, 2)) == 0
    t = push(c, 2, 2, 4.0, 3)
    assert len(t) == 1
    assert t.obs[0, 0] == 0 and t.action[0] == 0
    assert t.ret[0] == pytest.approx(1 + G * 2 + G**2 * 4)
    assert t.next_obs[0, 0] == 3 and t.discount[0] == pytest.approx(G**3)
    t = push(c, 3, 3, 8.0, 4)  # the window slides by one
    assert t.obs[0, 0] == 1 and t.ret[0] == pytest.approx(2 + G * 4 + G**2 * 8)


def test_terminal_tail_does_not_bootstrap():
    c = NStepCollector(1, 2, n_step=3, gamma=G)
    push(c, 0, 0, 1.0, 1)
    t = push(c, 1, 1, 2.0, 2, term=True)
    assert len(t) == 2
    np.testing.assert_allclose(t.ret, [1 + G * 2, 2])
    np.testing.assert_array_equal(t.discount, [0.0, 0.0])
    np.testing.assert_array_equal(t.next_obs[:, 0], [2, 2])


def test_truncated_tail_bootstraps_with_gamma_to_its_real_length():
    c = NStepCollector(1, 2, n_step=4, gamma=G)
    push(c, 0, 0, 1.0, 1)
    push(c, 1, 0, 2.0, 2)
    t = push(c, 2, 0, 4.0, 3, trunc=True)
    np.testing.assert_allclose(t.ret, [1 + G * 2 + G**2 * 4, 2 + G * 4, 4])
    np.testing.assert_allclose(t.discount, [G**3, G**2, G])
    np.testing.assert_array_equal(t.next_obs[:, 0], [3, 3, 3])


def test_no_window_crosses_an_episode_boundary():
    c = NStepCollector(1, 2, n_step=3, gamma=G)
    push(c, 0, 0, 1.0, 1)
    push(c, 1, 0, 1.0, 2, term=True)
    # next episode
    assert len(push(c, 10, 0, 5.0, 11)) == 0
    assert len(push(c, 11, 0, 5.0, 12)) == 0
    t = push(c, 12, 0, 5.0, 13)
    assert t.obs[0, 0] == 10 and t.ret[0] == pytest.approx(5 + G * 5 + G**2 * 5)


def test_an_exploratory_action_ends_the_windows_before_it():
    """Watkins's cut: windows that started earlier stop at the state where the exploratory
    action is taken and bootstrap from it; the exploratory step starts a window of its own."""
    c = NStepCollector(1, 2, n_step=3, gamma=G)
    push(c, 0, 0, 1.0, 1, explored=False)
    assert len(push(c, 1, 0, 2.0, 2, explored=False)) == 0
    t = push(c, 2, 3, 4.0, 3, explored=True)
    np.testing.assert_array_equal(t.obs[:, 0], [0, 1])
    np.testing.assert_allclose(t.ret, [1 + G * 2, 2])
    np.testing.assert_allclose(t.discount, [G**2, G])
    np.testing.assert_array_equal(t.next_obs[:, 0], [2, 2])
    push(c, 3, 0, 8.0, 4, explored=False)
    t = push(c, 4, 0, 16.0, 5, explored=False)  # the exploratory step's own window runs on
    assert t.obs[0, 0] == 2 and t.action[0] == 3
    assert t.ret[0] == pytest.approx(4 + G * 8 + G**2 * 16)
    assert t.discount[0] == pytest.approx(G**3)


def test_a_first_exploratory_action_cuts_nothing():
    c = NStepCollector(1, 2, n_step=2, gamma=G)
    assert len(push(c, 0, 1, 1.0, 1, explored=True)) == 0
    t = push(c, 1, 0, 2.0, 2, explored=False)
    assert len(t) == 1 and t.ret[0] == pytest.approx(1 + G * 2)


def test_parallel_envs_are_independent():
    c = NStepCollector(2, 2, n_step=2, gamma=G)
    o = np.array([[0, 0], [100, 100]], dtype=np.float32)
    c.push(
        o,
        np.array([0, 1]),
        np.array([1.0, 10.0]),
        o + 1,
        np.array([False, True]),
        np.array([False, False]),
    )
    t = c.push(
        o + 1,
        np.array([2, 3]),
        np.array([2.0, 20.0]),
        o + 2,
        np.array([False, False]),
        np.array([False, False]),
    )
    assert len(t) == 1 and t.obs[0, 0] == 0 and t.ret[0] == pytest.approx(1 + G * 2)


def test_replay_ring_buffer_overwrites_oldest():
    c = NStepCollector(1, 2, n_step=1, gamma=G)
    buf = ReplayBuffer(3, 2)
    for i in range(5):
        buf.add(push(c, i, 0, float(i), i + 1))
    assert buf.size == 3
    assert sorted(buf.ret.tolist()) == [2.0, 3.0, 4.0]
    batch = buf.sample(16, np.random.default_rng(0))
    assert set(batch.ret.tolist()) <= {2.0, 3.0, 4.0}


def batch_of(values: list[float]) -> Transitions:
    n = len(values)
    o = np.array(values, dtype=np.float32)[:, None].repeat(2, axis=1)
    return Transitions(o, np.zeros(n, np.int64), np.zeros(n), o, np.zeros(n))
