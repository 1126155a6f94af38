"""Exact planner: hand-solved maps, input errors, and a cross-check against brute force."""

from __future__ import annotations

import heapq
import json
import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from uavoran.cost import TrajectoryCost
from uavoran.errors import UserError
from uavoran.planner import Plan, Planner, plan_command
from uavoran.radio.radiomap import RadioMap

ALTITUDE_M = 100.0


def make_map(
    outage: np.ndarray, cell_size_m: float = 10.0, nofly: np.ndarray | None = None
) -> RadioMap:
    """A radio map with the given outage ``(ny, nx)`` and no-fly mask (roofs above the UAV)."""
    outage = np.asarray(outage, dtype=np.float64)
    heights = None if nofly is None else np.where(nofly, 2 * ALTITUDE_M, 0.0)
    return RadioMap(
        sinr_db=np.zeros_like(outage),
        outage=outage,
        cell_size_m=cell_size_m,
        altitude_m=ALTITUDE_M,
        name="test",
        building_height_m=heights,
    )


def centre(radio_map: RadioMap, iy: int, ix: int) -> np.ndarray:
    """Centre [m] of cell ``(iy, ix)``."""
    return radio_map.to_xy(np.array([iy, ix]))


def check_plan(radio_map: RadioMap, plan: Plan, cost: TrajectoryCost, step_m: float) -> None:
    """A reached plan moves one axis step at a time over free cells, and its cost is eq. 1."""
    path = plan.path_xy_m
    assert plan.reached
    assert path.shape == (plan.steps + 1, 2)
    moves = np.abs(np.diff(path, axis=0))
    expected = np.tile([0.0, step_m], (plan.steps, 1))
    np.testing.assert_allclose(np.sort(moves, axis=1), expected, atol=1e-9)
    assert radio_map.contains(path).all()
    cells = radio_map.to_cell(path)
    assert not radio_map.nofly[cells[:, 0], cells[:, 1]].any()
    outage = radio_map.outage_at(path[1:]).astype(np.float64)
    assert plan.outage_events == pytest.approx(outage.sum(), abs=1e-9)
    assert cost.of(outage) == pytest.approx(plan.cost, rel=1e-12, abs=1e-9)


# ---------------------------------------------------------------------- TrajectoryCost
def test_trajectory_cost_is_eq1() -> None:
    cost = TrajectoryCost(step_weight=2.0, outage_weight=10.0)
    assert cost.of(np.array([0.0, 0.5, 1.0])) == pytest.approx(2.0 * 3 + 10.0 * 1.5)
    assert cost.of(np.array([])) == 0.0
    assert TrajectoryCost().of(np.array([0.1])) == pytest.approx(1.0 + 1.0)


@pytest.mark.parametrize("kwargs", [{"step_weight": -1.0}, {"outage_weight": math.nan}])
def test_trajectory_cost_rejects_bad_weights(kwargs: dict[str, float]) -> None:
    with pytest.raises(UserError, match="must be finite and >= 0"):
        TrajectoryCost(**kwargs)


def test_trajectory_cost_rejects_2d() -> None:
    with pytest.raises(UserError, match="1-D"):
        TrajectoryCost().of(np.zeros((2, 2)))


# ---------------------------------------------------------------------- hand-solved maps
def test_straight_corridor_costs_its_steps() -> None:
    m = make_map(np.zeros((1, 20)))
    plan = Planner(m).plan(centre(m, 0, 0), centre(m, 0, 15), tolerance_m=0.0)
    assert plan.steps == 15
    assert plan.cost == 15.0
    assert plan.outage_events == 0.0
    np.testing.assert_allclose(plan.path_xy_m[-1], centre(m, 0, 15))
    check_plan(m, plan, TrajectoryCost(), 10.0)


@pytest.mark.parametrize(("tolerance_m", "end_ix"), [(30.0, 12), (29.9, 13), (0.0, 15)])
def test_tolerance_stops_at_first_node_within_it(tolerance_m: float, end_ix: int) -> None:
    m = make_map(np.zeros((1, 20)))
    plan = Planner(m).plan(centre(m, 0, 0), centre(m, 0, 15), tolerance_m=tolerance_m)
    assert plan.steps == end_ix
    np.testing.assert_allclose(plan.path_xy_m[-1], centre(m, 0, end_ix))


def test_tolerance_is_euclidean_and_inclusive() -> None:
    m = make_map(np.zeros((10, 10)))
    start = centre(m, 0, 0)
    # target 21 m right and 21 m up: Euclidean 29.7 m <= 30 m, so no move is needed
    plan = Planner(m).plan(start, start + np.array([21.0, 21.0]), tolerance_m=30.0)
    assert plan.reached and plan.steps == 0 and plan.cost == 0.0
    # 30 m right and 30 m up: the nearest node within 30 m is (10, 10) m off (28.3 m away)
    plan = Planner(m).plan(start, start + np.array([30.0, 30.0]), tolerance_m=30.0)
    assert plan.steps == 2
    assert np.hypot(*(plan.path_xy_m[-1] - start - 30.0)) <= 30.0
    assert (np.hypot(*(plan.path_xy_m[:-1] - start - 30.0).T) > 30.0).all()


def wall_map() -> RadioMap:
    """7 x 9 cells; column 4 has outage 1 on rows 0-5; row 6 is a free detour."""
    outage = np.zeros((7, 9))
    outage[:6, 4] = 1.0
    return make_map(outage)


def test_crossing_a_high_outage_wall_when_cheaper() -> None:
    m = wall_map()
    cost = TrajectoryCost(step_weight=1.0, outage_weight=10.0)
    plan = Planner(m, cost=cost).plan(centre(m, 0, 0), centre(m, 0, 8), tolerance_m=0.0)
    # straight: 8 steps + 10 * 1.0 = 18 < detour: 6 up + 8 across + 6 down = 20
    assert plan.steps == 8
    assert plan.outage_events == pytest.approx(1.0)
    assert plan.cost == pytest.approx(18.0)
    check_plan(m, plan, cost, 10.0)


def test_going_around_a_high_outage_wall_when_cheaper() -> None:
    m = wall_map()
    cost = TrajectoryCost(step_weight=1.0, outage_weight=15.0)
    plan = Planner(m, cost=cost).plan(centre(m, 0, 0), centre(m, 0, 8), tolerance_m=0.0)
    # straight: 8 + 15 = 23 > detour 20
    assert plan.steps == 20
    assert plan.outage_events == 0.0
    assert plan.cost == pytest.approx(20.0)
    check_plan(m, plan, cost, 10.0)


def test_nofly_wall_with_a_gap() -> None:
    nofly = np.zeros((7, 9), dtype=bool)
    nofly[:6, 4] = True
    m = make_map(np.zeros((7, 9)), nofly=nofly)
    plan = Planner(m).plan(centre(m, 0, 0), centre(m, 0, 8), tolerance_m=0.0)
    assert plan.steps == 20
    assert plan.cost == pytest.approx(20.0)
    cells = m.to_cell(plan.path_xy_m)
    assert (cells[cells[:, 1] == 4, 0] == 6).all()  # crosses column 4 only through the gap
    check_plan(m, plan, TrajectoryCost(), 10.0)


def test_five_metre_cells_ten_metre_steps() -> None:
    # 5 m cells: from the centre of cell (0, 0), 10 m steps visit every other cell only
    outage = np.zeros((6, 20))
    outage[:, 1::2] = 1.0  # cells between lattice nodes: never entered
    outage[0, 8] = 1.0  # the node at x = 42.5 m on the straight line
    m = make_map(outage, cell_size_m=5.0)
    cost = TrajectoryCost(step_weight=1.0, outage_weight=10.0)
    plan = Planner(m, step_m=10.0, cost=cost).plan((2.5, 2.5), (92.5, 2.5), tolerance_m=0.0)
    # straight: 9 steps + 10 = 19; around the bad node (up, 9 across... ): 11 steps, no outage
    assert plan.steps == 11
    assert plan.cost == pytest.approx(11.0)
    assert plan.outage_events == 0.0
    np.testing.assert_allclose((plan.path_xy_m - 2.5) % 10.0, 0.0, atol=1e-9)
    check_plan(m, plan, cost, 10.0)


# ---------------------------------------------------------------------- errors, unreachable
def test_start_in_nofly_raises() -> None:
    nofly = np.zeros((5, 5), dtype=bool)
    nofly[0, 0] = True
    m = make_map(np.zeros((5, 5)), nofly=nofly)
    with pytest.raises(UserError, match=r"start \(5, 5\) m is in a no-fly cell"):
        Planner(m).plan((5.0, 5.0), (45.0, 45.0))


@pytest.mark.parametrize("start", [(-5.0, 5.0), (5.0, 50.0), (60.0, 60.0)])
def test_start_outside_map_raises(start: tuple[float, float]) -> None:
    m = make_map(np.zeros((5, 5)))
    with pytest.raises(UserError, match=rf"start \({start[0]:g}, {start[1]:g}\) m is outside"):
        Planner(m).plan(start, (25.0, 25.0))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"start_xy_m": (np.nan, 5.0)},
        {"target_xy_m": (1.0, 2.0, 3.0)},
        {"tolerance_m": -1.0},
    ],
)
def test_bad_inputs_raise(kwargs: dict[str, object]) -> None:
    m = make_map(np.zeros((5, 5)))
    query = {"start_xy_m": (5.0, 5.0), "target_xy_m": (45.0, 45.0), "tolerance_m": 0.0}
    with pytest.raises(UserError):
        Planner(m).plan(**{**query, **kwargs})


def test_bad_step_raises() -> None:
    with pytest.raises(UserError, match="step_m"):
        Planner(make_map(np.zeros((5, 5))), step_m=0.0)


def test_unreachable_target() -> None:
    nofly = np.zeros((7, 7), dtype=bool)
    nofly[2:5, 2:5] = True
    nofly[3, 3] = False  # a free cell walled in
    m = make_map(np.zeros((7, 7)), nofly=nofly)
    start = centre(m, 0, 0)
    plan = Planner(m).plan(start, centre(m, 3, 3), tolerance_m=0.0)
    assert not plan.reached
    assert plan.steps == 0 and plan.cost == math.inf and plan.outage_events == 0.0
    np.testing.assert_allclose(plan.path_xy_m, [start])
    d = plan.to_dict()
    assert d["cost"] is None and d["reached"] is False
    json.dumps(d, allow_nan=False)
    # a target whose tolerance disc holds no lattice node at all
    far = Planner(m).plan(start, (500.0, 500.0), tolerance_m=30.0)
    assert not far.reached and far.cost == math.inf


def test_start_within_tolerance_needs_no_move() -> None:
    m = make_map(np.zeros((3, 3)))
    plan = Planner(m).plan(centre(m, 1, 1), centre(m, 2, 2), tolerance_m=30.0)
    assert plan.reached and plan.steps == 0 and plan.cost == 0.0


def test_target_outside_the_map_within_tolerance_is_reachable() -> None:
    m = make_map(np.zeros((1, 5)))
    plan = Planner(m).plan(centre(m, 0, 0), (65.0, 5.0), tolerance_m=20.0)
    assert plan.reached
    np.testing.assert_allclose(plan.path_xy_m[-1], (45.0, 5.0))


# ---------------------------------------------------------------------- caching, CLI JSON
def test_lattice_is_cached_per_offset() -> None:
    m = make_map(np.zeros((10, 10)))
    planner = Planner(m)
    a = planner.lattice(np.array([5.0, 5.0]))
    assert planner.lattice(np.array([25.0, 75.0])) is a
    b = planner.lattice(np.array([7.0, 5.0]))
    assert b is not a
    assert b.origin_xy_m == pytest.approx((7.0, 5.0))
    assert b.shape == (10, 10)  # x nodes 7, 17, ..., 97 < 100
    c = planner.lattice(np.array([0.0, 0.0]))
    assert c.origin_xy_m == pytest.approx((0.0, 0.0))
    assert planner.lattice(np.array([10.0, 99.9999999999])) is c  # offset 9.99999... ~ 0


def test_plan_many_matches_plan() -> None:
    rng = np.random.default_rng(3)
    m = make_map(rng.uniform(size=(12, 12)))
    planner = Planner(m)
    starts = m.to_xy(rng.integers(0, 12, size=(5, 2)))
    target = centre(m, 6, 6)
    plans = planner.plan_many(starts, target, tolerance_m=10.0)
    for s, p in zip(starts, plans, strict=True):
        assert p.cost == planner.plan(s, target, 10.0).cost


def test_plan_command_is_strict_json() -> None:
    m = make_map(np.zeros((1, 20)))
    out = plan_command(m, (5.0, 5.0), (155.0, 5.0), tolerance_m=30.0, step_m=10.0)
    assert out["steps"] == 12 and out["cost"] == 12.0 and out["reached"] is True
    assert out["outage_events"] == 0.0
    assert out["path"][0] == [5.0, 5.0] and out["path"][-1] == [125.0, 5.0]
    assert out["step_weight"] == 1.0 and out["outage_weight"] == 10.0
    assert json.loads(json.dumps(out, allow_nan=False)) == out


# ---------------------------------------------------------------------- brute-force cross-check
def brute_force_cost(
    radio_map: RadioMap,
    start: np.ndarray,
    target: np.ndarray,
    tolerance_m: float,
    step_m: float,
    cost: TrajectoryCost,
) -> float:
    """Bellman-Ford over the lattice ``start + step_m * (i, j)``, goal nodes terminal."""
    w, h = radio_map.size_m
    span = math.ceil(max(w, h) / step_m) + 1
    nodes: dict[tuple[int, int], tuple[float, bool]] = {}  # (i, j) -> (entry cost, is goal)
    for i in range(-span, span + 1):
        for j in range(-span, span + 1):
            xy = start + step_m * np.array([i, j], dtype=np.float64)
            if not radio_map.contains(xy):
                continue
            iy, ix = radio_map.to_cell(xy)
            if radio_map.nofly[iy, ix]:
                continue
            entry = cost.step_weight + cost.outage_weight * float(radio_map.outage[iy, ix])
            nodes[i, j] = (entry, bool(np.hypot(*(xy - target)) <= tolerance_m + 1e-9))
    dist = dict.fromkeys(nodes, math.inf)
    dist[0, 0] = 0.0
    for _ in range(len(nodes)):
        changed = False
        for (i, j), d in list(dist.items()):
            if d == math.inf or nodes[i, j][1]:  # goal nodes end the flight
                continue
            for v in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if v in nodes and d + nodes[v][0] < dist[v] - 1e-12:
                    dist[v] = d + nodes[v][0]
                    changed = True
        if not changed:
            break
    return min((dist[v] for v, (_, goal) in nodes.items() if goal), default=math.inf)


def python_dijkstra_cost(
    radio_map: RadioMap,
    start: np.ndarray,
    target: np.ndarray,
    tolerance_m: float,
    step_m: float,
    cost: TrajectoryCost,
) -> float:
    """Plain heap Dijkstra on positions, independent of the planner's lattice indexing."""
    heap = [(0.0, 0, 0)]
    seen: set[tuple[int, int]] = set()
    while heap:
        d, i, j = heapq.heappop(heap)
        if (i, j) in seen:
            continue
        seen.add((i, j))
        xy = start + step_m * np.array([i, j], dtype=np.float64)
        if np.hypot(*(xy - target)) <= tolerance_m + 1e-9:
            return d
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            nxy = start + step_m * np.array([a, b], dtype=np.float64)
            if (a, b) in seen or not radio_map.contains(nxy):
                continue
            iy, ix = radio_map.to_cell(nxy)
            if radio_map.nofly[iy, ix]:
                continue
            entry = cost.step_weight + cost.outage_weight * float(radio_map.outage[iy, ix])
            heapq.heappush(heap, (d + entry, a, b))
    return math.inf


@pytest.mark.parametrize("seed", range(100))
def test_matches_brute_force_on_random_tiny_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cell = float(rng.choice([5.0, 10.0]))
    ny, nx = rng.integers(2, 13, size=2)
    outage = rng.uniform(size=(ny, nx)) ** 2
    nofly = rng.uniform(size=(ny, nx)) < 0.25
    m = make_map(outage, cell_size_m=cell, nofly=nofly)
    free = np.argwhere(~nofly)
    if free.size == 0:
        pytest.skip("no free cell")
    iy, ix = free[rng.integers(len(free))]
    # a random point of a free cell, so that lattice offsets vary
    start = m.origin_m + (np.array([ix, iy]) + rng.uniform(0.05, 0.95, size=2)) * cell
    step = 10.0
    tolerance = float(rng.choice([0.0, 7.0, 10.0, 15.0, 30.0]))
    # a lattice node, jittered (by < 5.7 m) when the tolerance allows, as target
    jitter = rng.uniform(-4.0, 4.0, size=2) if tolerance > 0 else 0.0
    iy, ix = rng.integers(0, ny), rng.integers(0, nx)
    node = start + step * np.round((centre(m, iy, ix) - start) / step)
    target = node + jitter
    cost = TrajectoryCost(step_weight=float(rng.choice([0.0, 0.5, 1.0])), outage_weight=10.0)
    plan = Planner(m, step_m=step, cost=cost).plan(start, target, tolerance)
    expected = brute_force_cost(m, start, target, tolerance, step, cost)
    assert python_dijkstra_cost(m, start, target, tolerance, step, cost) == pytest.approx(
        expected, rel=1e-9, abs=1e-9
    )
    assert plan.cost == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert plan.reached == math.isfinite(expected)
    if plan.reached:
        check_plan(m, plan, cost, step)
        ends = np.hypot(*(plan.path_xy_m - target).T) <= tolerance + 1e-9
        assert ends[-1] and not ends[:-1].any()  # only the final node is in the goal area


def test_matches_scipy_csgraph_dijkstra() -> None:
    rng = np.random.default_rng(11)
    nofly = rng.uniform(size=(30, 30)) < 0.15
    nofly[0, 0] = False
    m = make_map(rng.uniform(size=(30, 30)), nofly=nofly)
    planner = Planner(m)
    start = centre(m, 0, 0)
    lat = planner.lattice(start)
    dist = dijkstra(lat.to_csgraph(), indices=0)
    for _ in range(20):
        target = rng.uniform(0, 300, size=2)
        goals = lat.goal_nodes(start, target, 30.0)
        expected = dist[goals[:, 0] * lat.shape[1] + goals[:, 1]].min() if goals.size else np.inf
        assert planner.plan(start, target, 30.0).cost == pytest.approx(expected, rel=1e-9)
