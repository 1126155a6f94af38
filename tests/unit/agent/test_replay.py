import numpy as np
import pytest

from uavoran.agent.replay import (
    NStepCollector,
    PrioritizedReplayBuffer,
    ReplayBuffer,
    SumTree,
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


def test_reward_terms_are_discounted_and_kept_apart():
    c = NStepCollector(1, 2, n_step=2, gamma=G, reward_shape=(2,))
    buf = ReplayBuffer(4, 2, reward_shape=(2,))
    assert len(push(c, 0, 0, [1.0, 10.0], 1)) == 0
    buf.add(push(c, 1, 0, [2.0, 20.0], 2))
    buf.add(push(c, 2, 0, [4.0, 40.0], 3, term=True))
    expected = [[1 + G * 2, 10 + G * 20], [2 + G * 4, 20 + G * 40], [4, 40]]
    assert buf.ret.shape == (4, 2)
    np.testing.assert_allclose(buf.ret[:3], expected, rtol=1e-6)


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


def test_sum_tree_finds_the_leaf_whose_running_sum_passes_the_mass():
    tree = SumTree(5)  # rounded up to 8 leaves
    tree.set(np.arange(5), np.array([1.0, 0.0, 2.0, 3.0, 4.0]))
    assert tree.total == 10.0
    # running sums: [0, 1) -> 0, [1, 3) -> 2 (leaf 1 is empty), [3, 6) -> 3, [6, 10) -> 4
    found = tree.find(np.array([0.0, 0.99, 1.0, 2.99, 3.0, 5.99, 6.0, 9.99]))
    np.testing.assert_array_equal(found, [0, 0, 2, 2, 3, 3, 4, 4])
    tree.set(np.array([4, 4]), np.array([7.0, 0.5]))  # the last value given wins
    assert tree.total == 6.5 and tree.leaf(np.array([4]))[0] == 0.5


def test_prioritized_replay_draws_in_proportion_to_priority_with_importance_weights():
    buf = PrioritizedReplayBuffer(4, 2, alpha=1.0, beta=1.0)
    buf.add(batch_of([0, 1, 2, 3]))
    # |TD| + eps: priorities 1, 2, 3, 4 (eps is tiny next to them)
    buf.update_priorities(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]) - buf.EPS)
    rng = np.random.default_rng(0)
    counts = np.zeros(4)
    for _ in range(500):
        t = buf.sample(40, rng)
        counts += np.bincount(t.obs[:, 0].astype(int), minlength=4)
        np.testing.assert_array_equal(t.index, t.obs[:, 0].astype(int))
    np.testing.assert_allclose(counts / counts.sum(), [0.1, 0.2, 0.3, 0.4], atol=0.01)
    # weights (N P(i))^-1 over their largest in the batch, i.e. min_batch(p) / p
    t = buf.sample(4, rng)
    priority = t.obs[:, 0].astype(np.float64) + 1.0
    np.testing.assert_allclose(t.weight, priority.min() / priority, rtol=1e-5)


def test_new_transitions_enter_at_the_highest_priority_so_far():
    buf = PrioritizedReplayBuffer(8, 2, alpha=0.5, beta=0.4)
    buf.add(batch_of([0, 1]))
    buf.update_priorities(np.array([0, 1]), np.array([9.0, 0.0]))
    buf.add(batch_of([2]))
    leaf = buf.tree.leaf(np.arange(3))
    np.testing.assert_allclose(leaf, np.array([9.0 + buf.EPS, buf.EPS, 9.0 + buf.EPS]) ** 0.5)


def test_uniform_replay_ignores_priorities():
    buf = ReplayBuffer(4, 2)
    buf.add(batch_of([0, 1, 2]))
    t = buf.sample(8, np.random.default_rng(0))
    assert t.index is None and t.weight is None
    buf.update_priorities(t.index, np.ones(8))  # a no-op, not an error
