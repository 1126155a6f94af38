"""Value propagation: the exact fixed point of the lattice MDP, checked against plain
Bellman iterations to convergence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uavoran.model.propagation import MOVE_SHIFTS, hover_floor, propagate, q_maps


def bellman_values(reward, cont, free, refuse, gamma, sweeps=20_000):
    """Jacobi iterations of the same MDP from the hover floor (the reference)."""
    h, w = reward.shape
    value = hover_floor(reward, refuse, gamma)
    for _ in range(sweeps):
        best = np.full((h, w), -np.inf)
        for db, da in MOVE_SHIFTS:
            q = reward - refuse + gamma * value  # blocked: stay
            yb = np.arange(h)[:, None] + db
            ya = np.arange(w)[None, :] + da
            inside = (yb >= 0) & (yb < h) & (ya >= 0) & (ya < w)
            yb_c, ya_c = np.clip(yb, 0, h - 1), np.clip(ya, 0, w - 1)
            yb_c, ya_c = np.broadcast_to(yb_c, (h, w)), np.broadcast_to(ya_c, (h, w))
            ok = inside & free[yb_c, ya_c]
            entry = reward[yb_c, ya_c] + cont[yb_c, ya_c] * value[yb_c, ya_c]
            best = np.maximum(best, np.where(ok, entry, q))
        new = np.where(free, best, value)
        if np.max(np.abs(new - value)) < 1e-12:
            return new
        value = new
    raise AssertionError("Bellman iterations did not converge")


def random_mdp(seed: int, h: int = 14, w: int = 17):
    rng = np.random.default_rng(seed)
    free = rng.random((h, w)) > 0.2
    goal = np.zeros((h, w), dtype=bool)
    goal[rng.integers(h), rng.integers(w)] = True
    free |= goal
    reward = -(0.1 + rng.random((h, w)))
    cont = np.where(goal, 0.0, 0.95)
    return reward, cont, free, goal


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_propagate_is_the_exact_fixed_point(seed: int) -> None:
    reward, cont, free, goal = random_mdp(seed)
    refuse, gamma = 0.3, 0.95
    exact = propagate(reward, cont, free, refuse, gamma)
    reference = bellman_values(reward, cont, free, refuse, gamma)
    mask = free & ~goal
    np.testing.assert_allclose(exact[mask], reference[mask], atol=1e-8)
    # nodes cut off from every goal hover forever
    floor = hover_floor(reward, refuse, gamma)
    assert np.all(exact[mask] >= floor[mask] - 1e-9)


def test_q_maps_reads_the_values_it_was_given() -> None:
    reward, cont, free, goal = random_mdp(3)
    refuse, gamma = 0.3, 0.95
    value = propagate(reward, cont, free, refuse, gamma)
    q = q_maps(*(torch.from_numpy(x) for x in (reward, cont, free, value)), refuse, gamma)
    mask = free & ~goal
    # the greedy Q's maximum is the value everywhere a flight can be
    np.testing.assert_allclose(q.numpy().max(axis=0)[mask], value[mask], atol=1e-9)
    # a move off the map is refused: the stay value
    b, a = 0, 5
    assert q[1, b, a] == pytest.approx(reward[b, a] - refuse + gamma * value[b, a])


def test_propagate_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="one 2-D shape"):
        propagate(np.zeros((3, 3)), np.zeros((3, 4)), np.ones((3, 3), dtype=bool), 0.1, 0.9)
