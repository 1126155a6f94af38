"""Exact optimal trajectory planner: the optimality oracle for every learned policy.

With a known radio map, the trajectory problem of the paper (eq. 1,
``min w1 * S(q) + w2 * Gamma(q)``) is a shortest path on the lattice the UAV flies on:

* the UAV starts at ``start_xy_m`` and moves forward/backward/left/right by ``step_m`` per step,
  so its positions are the lattice nodes ``start + step_m * (i, j)``;
* a node's outage probability is the outage of the radio-map cell containing it (the cell that
  :meth:`RadioMap.to_cell` returns, so a node on a cell border belongs to the upper cell);
  nodes outside the map or in no-fly cells are blocked (starts whose offsets differ by less
  than ``OFFSET_RESOLUTION_M`` share one lattice, so only a node within 1e-6 m of a cell
  border may be assigned to the neighbouring cell);
* the trajectory cost (:class:`TrajectoryCost`) is ``step_weight * steps + outage_weight *
  sum of the outage probability of every node entered`` (the start node is not counted, the
  final node is);
* the goal is reached at the first node within ``tolerance_m`` (Euclidean, inclusive) of the
  target point: the flight ends there, so no optimal path passes through the goal area before
  its last node.

:class:`Planner` caches one :class:`Lattice` per lattice offset (the start position modulo
``step_m``) and answers each query with A* in numba: edge costs are non-negative, and the
heuristic (the obstacle-free number of lattice steps to the goal area times the cheapest
possible step) is consistent, so the first goal node popped is optimal. An unreachable goal is
not an error: the plan has ``reached=False``, no moves and ``cost=inf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import scipy.sparse as sp

from uavoran.cost import TrajectoryCost
from uavoran.errors import UserError
from uavoran.radio.radiomap import RadioMap

#: Lattice offsets are quantised to this resolution [m] to key the lattice cache.
OFFSET_RESOLUTION_M = 1e-6
#: Slack [m] on the inclusive goal test ``distance <= tolerance_m`` against rounding.
_GOAL_SLACK_M = 1e-9


@dataclass
class Plan:
    """An optimal trajectory from a start point to the goal area.

    Attributes:
        path_xy_m: positions ``(steps + 1, 2)`` [m], the start first; just the start when the
            goal is unreachable.
        steps: number of moves.
        outage_events: expected outage events, the sum of the outage probability of the nodes
            entered (0 when unreachable).
        cost: trajectory cost (:class:`TrajectoryCost`); ``inf`` when unreachable.
        reached: whether the goal area can be reached.
    """

    path_xy_m: np.ndarray
    steps: int
    outage_events: float
    cost: float
    reached: bool

    def to_dict(self) -> dict[str, Any]:
        """Strict-JSON form: ``steps, outage_events, cost`` (None when unreachable), ``reached``
        and ``path`` (list of ``[x, y]`` [m])."""
        return {
            "steps": int(self.steps),
            "outage_events": float(self.outage_events),
            "cost": float(self.cost) if self.reached else None,
            "reached": bool(self.reached),
            "path": [[float(x), float(y)] for x, y in self.path_xy_m],
        }


@dataclass(frozen=True)
class Lattice:
    """The lattice graph of one offset: nodes ``origin_xy_m + step_m * (a, b)`` inside the map.

    Node ``(b, a)`` (row b along y, column a along x) has flat index ``b * nx + a``; its
    neighbours are the four nodes one step away. Entering node ``v`` costs ``entry_cost[v]``.

    Attributes:
        origin_xy_m: position of node ``(0, 0)`` [m], the lowest-left node inside the map.
        step_m: lattice spacing [m].
        outage: outage probability of each node's cell, shape ``(ny, nx)``.
        blocked: no-fly nodes, shape ``(ny, nx)``.
        entry_cost: ``step_weight + outage_weight * outage`` per node, ``inf`` where blocked,
            flat shape ``(ny * nx,)``.
        min_entry_cost: the cheapest entry cost of a free node (``inf`` if none).
    """

    origin_xy_m: tuple[float, float]
    step_m: float
    outage: np.ndarray
    blocked: np.ndarray
    entry_cost: np.ndarray
    min_entry_cost: float

    @property
    def shape(self) -> tuple[int, int]:
        """Lattice shape ``(ny, nx)``."""
        return self.outage.shape  # type: ignore[return-value]

    @classmethod
    def build(
        cls, radio_map: RadioMap, offset_m: tuple[float, float], step_m: float, cost: TrajectoryCost
    ) -> Lattice:
        """Lattice of the nodes ``radio_map.origin_m + offset_m + step_m * (a, b)`` in the map."""
        x_min, x_max, y_min, y_max = radio_map.extent_m
        xs = x_min + offset_m[0] + step_m * np.arange(math.ceil((x_max - x_min) / step_m) + 1)
        ys = y_min + offset_m[1] + step_m * np.arange(math.ceil((y_max - y_min) / step_m) + 1)
        xs, ys = xs[xs < x_max], ys[ys < y_max]
        if xs.size == 0 or ys.size == 0:
            raise UserError(f"radio map {radio_map.name!r} holds no lattice node")
        grid = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2)
        cells = radio_map.to_cell(grid)
        outage = radio_map.outage[cells[..., 0], cells[..., 1]].astype(np.float64)
        blocked = radio_map.nofly[cells[..., 0], cells[..., 1]]
        entry = cost.step_weight + cost.outage_weight * outage
        entry[blocked] = np.inf
        free = entry[~blocked]
        return cls(
            origin_xy_m=(float(xs[0]), float(ys[0])),
            step_m=step_m,
            outage=outage,
            blocked=blocked,
            entry_cost=entry.ravel(),
            min_entry_cost=float(free.min()) if free.size else math.inf,
        )

    def node_of(self, xy_m: np.ndarray) -> tuple[int, int]:
        """Nearest lattice index ``(b, a)`` of a point [m] (possibly outside the lattice)."""
        a = round((float(xy_m[0]) - self.origin_xy_m[0]) / self.step_m)
        b = round((float(xy_m[1]) - self.origin_xy_m[1]) / self.step_m)
        return b, a

    def goal_nodes(
        self, start_xy_m: np.ndarray, target_xy_m: np.ndarray, tolerance_m: float
    ) -> np.ndarray:
        """Free nodes within ``tolerance_m`` (inclusive) of the target: ``(k, 2)`` as ``(b, a)``.

        Node positions are taken as ``start_xy_m + step_m * (a - a0, b - b0)``, the positions
        a flight from ``start_xy_m`` (node ``(b0, a0)``) reports.
        """
        ny, nx = self.shape
        b0, a0 = self.node_of(start_xy_m)
        fa = a0 + (float(target_xy_m[0]) - float(start_xy_m[0])) / self.step_m
        fb = b0 + (float(target_xy_m[1]) - float(start_xy_m[1])) / self.step_m
        r = tolerance_m / self.step_m
        a = np.arange(max(0, math.ceil(fa - r) - 1), min(nx, math.floor(fa + r) + 2))
        b = np.arange(max(0, math.ceil(fb - r) - 1), min(ny, math.floor(fb + r) + 2))
        bb, aa = np.meshgrid(b, a, indexing="ij")
        dx = float(start_xy_m[0]) + self.step_m * (aa - a0) - float(target_xy_m[0])
        dy = float(start_xy_m[1]) + self.step_m * (bb - b0) - float(target_xy_m[1])
        inside = np.hypot(dx, dy) <= tolerance_m + _GOAL_SLACK_M
        inside &= ~self.blocked[bb, aa]
        return np.stack([bb[inside], aa[inside]], axis=-1)

    def to_csgraph(self) -> sp.csr_matrix:
        """The lattice as a directed ``scipy.sparse.csgraph`` CSR matrix (entry costs as weights).

        Explicit zero weights (``step_weight = 0`` over zero outage) are edges for csgraph.
        """
        ny, nx = self.shape
        idx = np.arange(ny * nx).reshape(ny, nx)
        src, dst = [], []
        for u, v in (
            (idx[:, :-1], idx[:, 1:]),
            (idx[:, 1:], idx[:, :-1]),
            (idx[:-1, :], idx[1:, :]),
            (idx[1:, :], idx[:-1, :]),
        ):
            src.append(u.ravel())
            dst.append(v.ravel())
        u, v = np.concatenate(src), np.concatenate(dst)
        free = np.isfinite(self.entry_cost[u]) & np.isfinite(self.entry_cost[v])
        u, v = u[free], v[free]
        return sp.csr_matrix((self.entry_cost[v], (u, v)), shape=(ny * nx, ny * nx))


@numba.njit(cache=True, inline="always")
def _before(f1: float, g1: float, f2: float, g2: float) -> bool:  # pragma: no cover - numba
    """Heap order: smaller f first; among equal f, larger g (deeper nodes) first."""
    return f1 < f2 or (f1 == f2 and g1 > g2)


@numba.njit(cache=True)
def _astar(
    entry_cost: np.ndarray,
    nx: int,
    start: int,
    is_goal: np.ndarray,
    row_b: np.ndarray,
    row_lo: np.ndarray,
    row_hi: np.ndarray,
    h_scale: float,
) -> tuple[np.ndarray, float]:  # pragma: no cover - numba
    """A* from ``start`` to the first goal node on the 4-neighbour lattice.

    The heuristic is ``h_scale`` times the obstacle-free number of steps to the union of the
    row intervals ``a in [row_lo[r], row_hi[r]]`` of rows ``b = row_b[r]``, a superset of the
    goal nodes; it is consistent since each step costs at least ``h_scale``. The open set is
    an indexed binary heap with decrease-key (each node in it at most once). Returns the path
    as flat node indices (start first) and its cost, or an empty path and ``inf`` if no goal
    is reachable.
    """
    n = entry_cost.size
    ny = n // nx
    dist = np.full(n, np.inf)
    parent = np.empty(n, np.int64)
    heur = np.empty(n)  # h of a node, set when first queued
    slot = np.full(n, -1, np.int32)  # heap slot of a node; -1 never queued, -2 settled
    hf = np.empty(n)  # per heap slot: f = g + h, g, node
    hg = np.empty(n)
    hv = np.empty(n, np.int32)
    n_rows = row_lo.size

    dist[start] = 0.0
    hf[0], hg[0], hv[0], slot[start] = 0.0, 0.0, start, 0
    size = 1
    goal = -1
    while size > 0:
        u = hv[0]
        gu = hg[0]
        slot[u] = -2
        size -= 1
        if size > 0:  # sift the last entry down from the root
            f, g, w = hf[size], hg[size], hv[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and _before(hf[c + 1], hg[c + 1], hf[c], hg[c]):
                    c += 1
                if not _before(hf[c], hg[c], f, g):
                    break
                hf[i], hg[i], hv[i] = hf[c], hg[c], hv[c]
                slot[hv[i]] = i
                i = c
            hf[i], hg[i], hv[i], slot[w] = f, g, w, i
        if is_goal[u]:
            goal = u
            break
        ua = u % nx
        ub = u // nx
        for k in range(4):
            if k == 0:
                if ua + 1 >= nx:
                    continue
                v = u + 1
            elif k == 1:
                if ua == 0:
                    continue
                v = u - 1
            elif k == 2:
                if ub + 1 >= ny:
                    continue
                v = u + nx
            else:
                if ub == 0:
                    continue
                v = u - nx
            sv = slot[v]
            if sv == -2:
                continue
            gv = gu + entry_cost[v]
            if gv >= dist[v]:  # also rejects blocked nodes (inf cost)
                continue
            if sv == -1:  # first time queued: compute h, append a slot
                va = v % nx
                vb = v // nx
                h = nx + ny  # exceeds any lattice distance
                for r in range(n_rows):
                    lo, hi = row_lo[r], row_hi[r]
                    da = lo - va if va < lo else (va - hi if va > hi else 0)
                    dab = da + abs(vb - row_b[r])
                    if dab < h:
                        h = dab
                heur[v] = h_scale * h
                i = size
                size += 1
            else:  # decrease-key
                i = sv
            dist[v] = gv
            parent[v] = u
            f = gv + heur[v]
            while i > 0:  # sift up
                p = (i - 1) // 2
                if not _before(f, gv, hf[p], hg[p]):
                    break
                hf[i], hg[i], hv[i] = hf[p], hg[p], hv[p]
                slot[hv[i]] = i
                i = p
            hf[i], hg[i], hv[i], slot[v] = f, gv, v, i
    if goal < 0:
        return np.empty(0, np.int64), np.inf
    length = 1
    v = goal
    while v != start:
        v = parent[v]
        length += 1
    path = np.empty(length, np.int64)
    v = goal
    for i in range(length - 1, -1, -1):
        path[i] = v
        v = parent[v]
    return path, dist[goal]


class Planner:
    """Exact optimal planner on one radio map; build once, query many times.

    Args:
        radio_map: the radio map (outage and no-fly cells).
        step_m: length of one move [m] (``v_max * dt``; default 10 m).
        cost: the trajectory cost to minimise (paper eq. 1).
    """

    def __init__(
        self, radio_map: RadioMap, step_m: float = 10.0, cost: TrajectoryCost | None = None
    ) -> None:
        if not (math.isfinite(step_m) and step_m > 0):
            raise UserError(f"planner: step_m must be finite and > 0, got {step_m}")
        self.radio_map = radio_map
        self.step_m = float(step_m)
        self.cost = cost if cost is not None else TrajectoryCost()
        self._lattices: dict[tuple[int, int], Lattice] = {}

    def lattice(self, start_xy_m: np.ndarray) -> Lattice:
        """The cached lattice through ``start_xy_m`` [m], keyed by its offset modulo ``step_m``."""
        x0, y0 = self.radio_map.origin_m
        n_res = round(self.step_m / OFFSET_RESOLUTION_M)
        kx, ky = (
            round(((float(p) - o) % self.step_m) / OFFSET_RESOLUTION_M) % n_res
            for p, o in zip(start_xy_m, (x0, y0), strict=True)
        )
        key = (kx, ky)
        if key not in self._lattices:
            offset = (key[0] * OFFSET_RESOLUTION_M, key[1] * OFFSET_RESOLUTION_M)
            self._lattices[key] = Lattice.build(self.radio_map, offset, self.step_m, self.cost)
        return self._lattices[key]

    def plan(
        self, start_xy_m: np.ndarray, target_xy_m: np.ndarray, tolerance_m: float = 30.0
    ) -> Plan:
        """Optimal trajectory from ``start_xy_m`` [m] to within ``tolerance_m`` [m] of the target.

        Raises:
            UserError: the start is outside the map or in a no-fly cell, or an input is not
                finite (the target may lie outside the map).
        """
        start = _point(start_xy_m, "start")
        target = _point(target_xy_m, "target")
        if not (math.isfinite(tolerance_m) and tolerance_m >= 0):
            raise UserError(f"planner: tolerance_m must be finite and >= 0, got {tolerance_m}")
        where = f"start ({start[0]:g}, {start[1]:g}) m"
        if not self.radio_map.contains(start):
            x_min, x_max, y_min, y_max = self.radio_map.extent_m
            raise UserError(
                f"{where} is outside the radio map {self.radio_map.name!r} "
                f"(x in [{x_min:g}, {x_max:g}), y in [{y_min:g}, {y_max:g}))"
            )
        lat = self.lattice(start)
        ny, nx = lat.shape
        b0, a0 = lat.node_of(start)
        if not (0 <= b0 < ny and 0 <= a0 < nx):  # within OFFSET_RESOLUTION_M of the border
            raise UserError(f"{where} is on the border of the radio map {self.radio_map.name!r}")
        if lat.blocked[b0, a0]:
            raise UserError(f"{where} is in a no-fly cell of the radio map {self.radio_map.name!r}")

        goals = lat.goal_nodes(start, target, tolerance_m)
        if goals.size == 0:
            return _unreachable(start)
        is_goal = np.zeros(ny * nx, dtype=np.bool_)
        is_goal[goals[:, 0] * nx + goals[:, 1]] = True
        rows = np.arange(goals[:, 0].min(), goals[:, 0].max() + 1, dtype=np.int64)
        row_lo = np.full(rows.size, nx, dtype=np.int64)
        row_hi = np.full(rows.size, -1, dtype=np.int64)
        np.minimum.at(row_lo, goals[:, 0] - rows[0], goals[:, 1])
        np.maximum.at(row_hi, goals[:, 0] - rows[0], goals[:, 1])
        has = row_hi >= 0  # rows of the goal box with no free goal node drop out
        nodes, total = _astar(
            lat.entry_cost,
            nx,
            b0 * nx + a0,
            is_goal,
            rows[has],
            row_lo[has],
            row_hi[has],
            lat.min_entry_cost,
        )
        if nodes.size == 0:
            return _unreachable(start)
        # positions from the start itself, so the path is exactly start + step_m * (i, j)
        moves = np.stack([nodes % nx - a0, nodes // nx - b0], axis=-1)
        path = start + self.step_m * moves.astype(np.float64)
        outage = lat.outage.ravel()[nodes[1:]]
        return Plan(
            path_xy_m=path,
            steps=int(nodes.size - 1),
            outage_events=float(outage.sum()),
            cost=float(total),
            reached=True,
        )

    def plan_many(
        self, starts_xy_m: np.ndarray, targets_xy_m: np.ndarray, tolerance_m: float = 30.0
    ) -> list[Plan]:
        """:meth:`plan` for each start ``(k, 2)`` [m]; targets ``(k, 2)`` or one ``(2,)`` [m]."""
        starts = np.asarray(starts_xy_m, dtype=np.float64).reshape(-1, 2)
        targets = np.broadcast_to(np.asarray(targets_xy_m, dtype=np.float64), starts.shape)
        return [self.plan(s, t, tolerance_m) for s, t in zip(starts, targets, strict=True)]


def plan_command(
    radio_map: RadioMap,
    start_xy_m: np.ndarray,
    target_xy_m: np.ndarray,
    tolerance_m: float = 30.0,
    step_m: float = 10.0,
    cost: TrajectoryCost | None = None,
) -> dict[str, Any]:
    """The JSON the ``plan`` CLI command prints: :meth:`Plan.to_dict` plus the query."""
    planner = Planner(radio_map, step_m=step_m, cost=cost)
    plan = planner.plan(start_xy_m, target_xy_m, tolerance_m)
    return {
        **plan.to_dict(),
        "map": radio_map.name,
        "start_xy_m": [float(v) for v in _point(start_xy_m, "start")],
        "target_xy_m": [float(v) for v in _point(target_xy_m, "target")],
        "tolerance_m": float(tolerance_m),
        "step_m": planner.step_m,
        "step_weight": planner.cost.step_weight,
        "outage_weight": planner.cost.outage_weight,
    }


def _point(xy_m: np.ndarray, what: str) -> np.ndarray:
    """A finite ``(2,)`` float64 point [m], or a :class:`UserError` naming ``what``."""
    p = np.asarray(xy_m, dtype=np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise UserError(f"planner: {what} must be a finite (x, y) point in m, got {xy_m!r}")
    return p


def _unreachable(start: np.ndarray) -> Plan:
    """The plan of an unreachable goal: no moves, ``cost = inf``."""
    return Plan(
        path_xy_m=start.reshape(1, 2).copy(),
        steps=0,
        outage_events=0.0,
        cost=math.inf,
        reached=False,
    )
