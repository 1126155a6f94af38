"""Generated cities to pre-train a generalist on: ``gen-<seed>`` is one simulated city.

Each seed draws, independently: the map side (1-3 km, 10 m grid), the ITU-R building
statistics (built-up ratio, density, height scale and cap, blocks per side), the O-RU sites
(3-9 sites, uniform or on a jittered lattice, 3 sectors at a random orientation), and a launch
and a target area (squares of 15 % and 25 % of the map side) at two different corners or side
midpoints, their centres at least 0.6 map sides apart (Manhattan). S_max is twice the Manhattan
distance between the areas' centres, in steps, at least 300.

The held-out cities of every study (``env1``, ``env2``, ``munich``, ``etoile``) and every other
named scenario are never generated: :data:`HELD_OUT` lists them, and a generated city is only
ever drawn from its own seed (a test checks that no generated map equals a named one).
``florence`` and ``san_francisco`` are held out too: they stay free for validation.
"""

from __future__ import annotations

import re
from typing import TypedDict

import numpy as np

from uavoran.radio.channel import SiteLayout
from uavoran.radio.city import CityConfig
from uavoran.radio.simulated import SimulatedCity

PREFIX = "gen-"
_NAME = re.compile(r"^gen-(\d{1,9})$")
_POOL = re.compile(r"^generated(?:-(\d{1,4}))?$")
HELD_OUT = ("env1", "env2", "munich", "etoile", "florence", "san_francisco", "base")
"""Named scenarios, none of which (nor any map derived from one) enters pre-training."""
PRETRAIN_POOL = "generated"
"""The name of the pre-training pool: the first :data:`PRETRAIN_CITIES` generated cities
(``generated-<N>``: the first N)."""
PRETRAIN_CITIES = 64

_LAUNCH_SIDE = 0.15
_TARGET_SIDE = 0.25
_MARGIN_M = 50.0


def generated_seed(name: str) -> int | None:
    """The seed of a ``gen-<seed>`` name, else None."""
    match = _NAME.match(name)
    return int(match.group(1)) if match else None


def pool_names(name: str) -> tuple[str, ...]:
    """The cities a scenario name flies: a pool's (``generated``, ``generated-<N>``), or the
    one named."""
    match = _POOL.match(name)
    if match is None:
        return (name,)
    count = int(match.group(1) or PRETRAIN_CITIES)
    return tuple(f"{PREFIX}{i}" for i in range(max(1, count)))


def _anchors(size_m: float) -> np.ndarray:
    """The 4 corners and 4 side midpoints of a square map, ``(8, 2)`` [m] (unit positions)."""
    u = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0], [0.5, 1], [0, 0.5], [1, 0.5]])
    return u * size_m


Box = tuple[float, float, float, float]
"""An axis-aligned area ``(x_min, x_max, y_min, y_max)`` [m]."""


class GeneratedAreas(TypedDict):
    """A generated city's launch and target areas and its episode length."""

    launch: Box
    target: Box
    max_steps: int


def _square(anchor_m: np.ndarray, side_m: float, size_m: float) -> Box:
    """An axis-aligned square of ``side_m`` around ``anchor_m``, pushed inside the map."""
    lo = np.clip(anchor_m - side_m / 2, _MARGIN_M, size_m - _MARGIN_M - side_m)
    return (float(lo[0]), float(lo[0] + side_m), float(lo[1]), float(lo[1] + side_m))


def _sites(rng: np.random.Generator, size_m: float) -> SiteLayout:
    n = int(rng.integers(3, 10))
    if rng.random() < 0.5:  # uniform over the map, away from its edges
        xy = rng.uniform(0.1 * size_m, 0.9 * size_m, (n, 2))
    else:  # a jittered lattice
        k = int(np.ceil(np.sqrt(n)))
        grid = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2) + 0.5) / k
        xy = (grid[rng.permutation(len(grid))[:n]] + rng.normal(0, 0.05, (n, 2))) * size_m
        xy = np.clip(xy, 0.05 * size_m, 0.95 * size_m)
    turn = float(rng.uniform(0.0, 120.0))
    return SiteLayout(
        positions_m=tuple((round(float(x), 1), round(float(y), 1)) for x, y in xy),
        height_m=float(rng.uniform(20.0, 35.0)),
        sector_boresights_deg=tuple(round(turn + b, 1) for b in (-120.0, 0.0, 120.0)),
    )


def generated_city(seed: int) -> tuple[SimulatedCity, GeneratedAreas]:
    """The city spec of ``gen-<seed>`` and its areas: ``launch`` and ``target`` as
    ``(x_min, x_max, y_min, y_max)`` [m] and ``max_steps``."""
    rng = np.random.default_rng(np.random.SeedSequence([0x6E6, seed]))
    size_m = float(rng.choice(np.arange(1000.0, 3001.0, 250.0)))
    height = float(rng.uniform(8.0, 50.0))
    city = CityConfig(
        size_m=size_m,
        built_up_ratio=round(float(rng.uniform(0.1, 0.6)), 3),
        buildings_per_km2=round(float(rng.uniform(100.0, 800.0)), 1),
        height_scale_m=round(height, 1),
        max_height_m=round(float(min(120.0, height * rng.uniform(1.5, 3.0))), 1),
        blocks_per_side=int(rng.integers(2, 7)),
    )
    anchors = _anchors(size_m)
    while True:
        a, b = rng.choice(len(anchors), 2, replace=False)
        launch = _square(anchors[a], _LAUNCH_SIDE * size_m, size_m)
        target = _square(anchors[b], _TARGET_SIDE * size_m, size_m)
        centres = [np.array([(s[0] + s[1]) / 2, (s[2] + s[3]) / 2]) for s in (launch, target)]
        if np.abs(centres[0] - centres[1]).sum() >= 0.6 * size_m:
            break
    steps = int(np.abs(centres[0] - centres[1]).sum() / 10.0)
    spec = SimulatedCity(city=city, sites=_sites(rng, size_m))
    return spec, {"launch": launch, "target": target, "max_steps": max(300, 2 * steps)}
