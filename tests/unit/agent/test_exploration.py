import numpy as np
import pytest

from uavoran.agent.exploration import Exploration


def test_epsilon_greedy_explores_at_the_rate_asked():
    explore = Exploration(4000, 4)
    greedy = np.zeros(4000, dtype=np.int64)
    rng = np.random.default_rng(0)
    changed = (explore(greedy, 0.3, rng) != greedy).mean()
    # a random action equals the greedy one a quarter of the time
    assert changed == pytest.approx(0.3 * 3 / 4, abs=0.03)
    assert (explore(greedy, 0.0, rng) == greedy).all()


def test_held_actions_last_their_hold_and_keep_the_exploratory_fraction():
    n, hold = 2000, 5
    explore = Exploration(n, 4, hold_steps=hold)
    rng = np.random.default_rng(1)
    greedy = np.full(n, -1)  # not an action: every step that differs from it explores
    steps = np.stack([explore(greedy, 0.2, rng) for _ in range(400)])
    exploring = steps >= 0
    assert exploring.mean() == pytest.approx(0.2, rel=0.15)
    # every run of exploratory steps is whole holds of one action
    for row, flags in zip(steps.T[:50], exploring.T[:50], strict=True):
        edges = np.flatnonzero(np.diff(np.r_[0, flags.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b < len(flags):  # not cut off by the end of the record
                assert (b - a) % hold == 0
            assert len(set(row[a : a + hold])) == 1


def test_an_ended_episode_drops_its_held_action():
    explore = Exploration(3, 4, hold_steps=10)
    rng = np.random.default_rng(0)
    greedy = np.full(3, -1)
    while (explore.left == 0).any():
        explore(greedy, 1.0, rng)
    explore.end_episodes(np.array([True, False, False]))
    assert explore(greedy, 0.0, rng)[0] == -1
    assert (explore(greedy, 0.0, rng)[1:] >= 0).all()


def test_hold_must_be_positive():
    with pytest.raises(ValueError, match="hold_steps"):
        Exploration(1, 4, hold_steps=0)
