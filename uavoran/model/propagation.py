"""Value propagation over the lattice a UAV flies: the planning step of the planning network,
and of the exact teacher that labels its pre-training.

A raster holds one lattice node per cell (row ``b`` along +y, column ``a`` along +x); a move
enters one of the four neighbours. With a per-node reward ``R`` (the reward of entering that
node), a continuation ``cont`` (``gamma`` everywhere but at goal nodes, where a flight ends:
0) and ``free`` (False at no-fly nodes and outside the map), the optimal values satisfy

    ``Q(x, a) = R(y) + cont(y) V(y)``   for the free neighbour ``y = x + a``,
    ``Q(x, a) = R(x) - refuse + gamma V(x)``   when ``x + a`` is blocked (the UAV stays),
    ``V(x) = max_a Q(x, a)``.

:func:`propagate` solves this fixed point exactly, as many Bellman iterations as the map
needs, with a label-correcting search in numba (values settle largest first, as in Dijkstra;
a node improved after it settled is queued again, so the result is exact even where
discounting breaks Dijkstra's order). :func:`q_maps` reads every node's Q off the
values, in torch.
"""

from __future__ import annotations

import numba
import numpy as np
import torch

MOVE_SHIFTS = ((1, 0), (-1, 0), (0, -1), (0, 1))
"""``(db, da)`` of the actions forward (+y), backward (-y), left (-x), right (+x)
(:data:`uavoran.lattice.MOVES` in raster rows and columns)."""


def hover_floor(reward: np.ndarray, refuse: float, gamma: float) -> np.ndarray:
    """The value of a node that never reaches a goal: refusing a move forever."""
    return (reward - refuse) / (1.0 - gamma)


def propagate(
    reward: np.ndarray, cont: np.ndarray, free: np.ndarray, refuse: float, gamma: float
) -> np.ndarray:
    """The exact optimal values ``V`` ``(H, W)`` float64 of the lattice MDP above.

    Nodes that reach no goal keep :func:`hover_floor`; values at goal and blocked nodes are
    that floor too and mean nothing (no flight is ever there: it ended, or cannot enter).
    ``reward`` must be <= 0 wherever it is free.
    """
    reward = np.ascontiguousarray(reward, dtype=np.float64)
    cont = np.ascontiguousarray(cont, dtype=np.float64)
    free = np.ascontiguousarray(free, dtype=np.bool_)
    if reward.shape != cont.shape or reward.shape != free.shape or reward.ndim != 2:
        raise ValueError(f"reward, cont and free must share one 2-D shape: {reward.shape}")
    return _propagate(reward, cont, free, float(refuse), float(gamma))


@numba.njit(cache=True)
def _push(keys, nodes, size, key, node):  # pragma: no cover - numba
    i = size
    while i > 0:
        p = (i - 1) // 2
        if keys[p] >= key:
            break
        keys[i], nodes[i] = keys[p], nodes[p]
        i = p
    keys[i], nodes[i] = key, node
    return size + 1


@numba.njit(cache=True, nogil=True)  # no Python object inside: other threads run meanwhile
def _propagate(reward, cont, free, refuse, gamma):  # pragma: no cover - numba
    ny, nx = reward.shape
    n = ny * nx
    r, c, f = reward.ravel(), cont.ravel(), free.ravel()
    value = (r - refuse) / (1.0 - gamma)
    entry = np.full(n, -np.inf)  # value of entering a node: r + cont * V
    cap = 8 * n + 16
    keys = np.empty(cap)
    nodes = np.empty(cap, np.int64)
    size = 0
    for u in range(n):
        if f[u] and c[u] == 0.0:  # a goal: entering it ends the flight
            entry[u] = r[u]
            size = _push(keys, nodes, size, entry[u], u)
    while size > 0:
        key, y = keys[0], nodes[0]
        size -= 1
        if size > 0:  # sift the last entry down from the root
            k, w = keys[size], nodes[size]
            i = 0
            while True:
                child = 2 * i + 1
                if child >= size:
                    break
                if child + 1 < size and keys[child + 1] > keys[child]:
                    child += 1
                if keys[child] <= k:
                    break
                keys[i], nodes[i] = keys[child], nodes[child]
                i = child
            keys[i], nodes[i] = k, w
        if key < entry[y]:  # stale: y improved since this entry was queued
            continue
        yb, ya = y // nx, y % nx
        for m in range(4):
            if m == 0:
                if yb == 0:
                    continue
                x = y - nx  # x moves forward (+y) into y
            elif m == 1:
                if yb + 1 >= ny:
                    continue
                x = y + nx
            elif m == 2:
                if ya + 1 >= nx:
                    continue
                x = y + 1  # x moves left (-x) into y
            else:
                if ya == 0:
                    continue
                x = y - 1
            if not f[x] or c[x] == 0.0 or key <= value[x]:
                continue
            value[x] = key
            entry[x] = r[x] + c[x] * key
            if size >= cap:  # cannot happen with 4 neighbours per node; kept as a guard
                raise RuntimeError("propagation queue overflow")
            size = _push(keys, nodes, size, entry[x], x)
    return value.reshape(ny, nx)


def _shifted(t: torch.Tensor, db: int, da: int, fill: float) -> torch.Tensor:
    """``t[..., b + db, a + da]`` at every ``(b, a)``, ``fill`` where that is off the raster."""
    out = torch.full_like(t, fill)
    h, w = t.shape[-2:]
    dst_b = slice(max(0, -db), h - max(0, db))
    src_b = slice(max(0, db), h - max(0, -db))
    dst_a = slice(max(0, -da), w - max(0, da))
    src_a = slice(max(0, da), w - max(0, -da))
    out[..., dst_b, dst_a] = t[..., src_b, src_a]
    return out


def q_maps(
    reward: torch.Tensor,
    cont: torch.Tensor,
    free: torch.Tensor,
    value: torch.Tensor,
    refuse: torch.Tensor | float,
    gamma: float,
) -> torch.Tensor:
    """``Q`` ``(..., 4, H, W)`` of every node and move from values ``(..., H, W)``."""
    entry = reward + cont * value
    stay = reward - refuse + gamma * value
    free = free.to(reward.dtype)
    qs = []
    for db, da in MOVE_SHIFTS:
        ok = _shifted(free, db, da, 0.0)
        qs.append(torch.where(ok > 0, _shifted(entry, db, da, 0.0), stay))
    return torch.stack(qs, dim=-3)
