"""Simulated cities: ITU-R statistical building layout and geometric line of sight.

The layout is SNARM's (Zeng et al.): ``N = beta * D^2`` square buildings of side
``sqrt(alpha / beta)`` laid out on a regular lattice inside ``b x b`` blocks separated by roads,
with Rayleigh(gamma) heights capped at a maximum (ITU-R P.1410 statistical model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

LOS_MODELS = ("geometric", "snarm")


@dataclass(frozen=True)
class CityConfig:
    """Parameters of the ITU-R statistical city.

    Attributes:
        size_m: side D of the square area [m].
        built_up_ratio: alpha, fraction of land covered by buildings.
        buildings_per_km2: beta, building density [1/km^2].
        height_scale_m: gamma, Rayleigh scale of building heights [m].
        max_height_m: heights are capped here [m].
        min_height_m: heights are floored here [m].
        blocks_per_side: the area is split into ``blocks_per_side^2`` blocks.
        road_width_m: width of the roads between blocks [m].
    """

    size_m: float = 2000.0
    built_up_ratio: float = 0.3
    buildings_per_km2: float = 300.0
    height_scale_m: float = 50.0
    max_height_m: float = 90.0
    min_height_m: float = 0.0
    blocks_per_side: int = 3
    road_width_m: float = 20.0


@dataclass(frozen=True)
class Buildings:
    """Square building footprints: centres ``(N, 2)`` [m], common side [m], heights ``(N,)`` [m]."""

    centers_m: np.ndarray
    side_m: float
    heights_m: np.ndarray


def generate_buildings(city: CityConfig, rng: np.random.Generator) -> Buildings:
    """Draw the buildings of one random city (only the heights are random)."""
    d_km = city.size_m / 1000.0
    n_total = round(city.buildings_per_km2 * d_km**2)
    side_m = float(np.sqrt(city.built_up_ratio * city.size_m**2 / n_total))
    b = city.blocks_per_side
    block_m = (city.size_m - (b - 1) * city.road_width_m) / b
    block_centers = np.arange(b) * (block_m + city.road_width_m) + block_m / 2
    per_block = np.full(b * b, n_total // (b * b))
    per_block[: n_total % (b * b)] += 1
    centers = []
    for idx, count in enumerate(per_block):
        cx, cy = block_centers[idx // b], block_centers[idx % b]
        per_row = int(np.ceil(np.sqrt(count)))
        offsets = np.linspace(-(block_m - 2 * side_m) / 2, (block_m - 2 * side_m) / 2, per_row)
        gx, gy = np.meshgrid(offsets, offsets)
        pts = np.stack([gx.ravel() + cx, gy.ravel() + cy], axis=1)[:count]
        centers.append(pts)
    heights = np.clip(
        rng.rayleigh(city.height_scale_m, n_total), city.min_height_m, city.max_height_m
    )
    return Buildings(np.concatenate(centers), side_m, heights)


def rasterize_heights(buildings: Buildings, xs_m: np.ndarray, ys_m: np.ndarray) -> np.ndarray:
    """Roof height ``(ny, nx)`` [m] at the grid points ``xs_m`` x ``ys_m`` (0 on open ground)."""
    height = np.zeros((len(ys_m), len(xs_m)), dtype=np.float64)
    half = buildings.side_m / 2
    for (cx, cy), h in zip(buildings.centers_m, buildings.heights_m, strict=True):
        ix = slice(np.searchsorted(xs_m, cx - half), np.searchsorted(xs_m, cx + half, "right"))
        iy = slice(np.searchsorted(ys_m, cy - half), np.searchsorted(ys_m, cy + half, "right"))
        height[iy, ix] = np.maximum(height[iy, ix], h)
    return height


@numba.njit(parallel=True, cache=True)
def _los_kernel(
    height, x0, y0, cell, points, sites, step, footprint_blocks
):  # pragma: no cover - numba
    n_p, n_s = points.shape[0], sites.shape[0]
    ny, nx = height.shape
    los = np.ones((n_p, n_s), dtype=np.bool_)
    for p in numba.prange(n_p):
        for s in range(n_s):
            dx = points[p, 0] - sites[s, 0]
            dy = points[p, 1] - sites[s, 1]
            dz = points[p, 2] - sites[s, 2]
            n = max(2, int(np.sqrt(dx * dx + dy * dy) / step) + 2)
            for k in range(n):
                t = k / (n - 1)
                ix = int(np.floor((sites[s, 0] + t * dx - x0) / cell))
                iy = int(np.floor((sites[s, 1] + t * dy - y0) / cell))
                if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
                    continue
                roof = height[iy, ix]
                if (footprint_blocks and roof > 0.0) or roof > sites[s, 2] + t * dz:
                    los[p, s] = False
                    break
    return los


def line_of_sight(
    height_m: np.ndarray,
    origin_m: tuple[float, float],
    cell_size_m: float,
    points_m: np.ndarray,
    sites_m: np.ndarray,
    model: str = "geometric",
) -> np.ndarray:
    """LoS ``(P, S)`` between 3-D points ``(P, 3)`` and sites ``(S, 3)`` [m].

    The straight segment is sampled every half cell. ``model="geometric"``: a sample below the
    roof of the cell it falls in blocks the link. ``model="snarm"``: any building footprint the
    segment crosses blocks it, whatever its height; this is what SNARM's published code
    computes (it compares roof heights in metres with segment heights in kilometres) and it
    reproduces SNARM's published outage statistics. Samples outside the map are open ground.
    """
    if model not in LOS_MODELS:
        raise ValueError(f"unknown LoS model {model!r}; expected one of {LOS_MODELS}")
    return _los_kernel(
        np.ascontiguousarray(height_m, dtype=np.float64),
        float(origin_m[0]),
        float(origin_m[1]),
        float(cell_size_m),
        np.ascontiguousarray(points_m, dtype=np.float64),
        np.ascontiguousarray(sites_m, dtype=np.float64),
        float(cell_size_m) / 2,
        model == "snarm",
    )
