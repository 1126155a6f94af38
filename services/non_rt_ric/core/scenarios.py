"""The library's scenarios, and the registered ones, as the rApp serves them: descriptions,
radio-map pictures (drawn once per scenario) and demand identification over the scenario's
candidate positions. A registered scenario's name is immutable (the SDL refuses other content
under it), so what is drawn or computed once per name stays right."""

from __future__ import annotations

import io
import tempfile
import threading
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np

from uavoran.demand import DemandResult, identify_target
from uavoran.env.config import EnvConfig
from uavoran.env.core import EpisodeSampler
from uavoran.env.scenarios import SCENARIOS, Area, Scenario, get_named_scenario
from uavoran.errors import UserError
from uavoran.link import DemandConfig

Within = Literal["target-area", "map"]
"""Where p* may be: a free cell of the scenario's target area (as in the environment's
episodes, :class:`EpisodeSampler`), or any free cell of the map (``uavoran demand``'s
default)."""

USERS_PER_AREA = EnvConfig().n_users
"""Users drawn in an area when a mission names no user positions (M of the environment)."""


def resolve(name: str) -> Scenario:
    """The scenario a request names (the library's, a generated city, or a registered one,
    which may be asked of the SDL): the one lookup of a request; :class:`UserError` naming the
    known ones if it is none of them."""
    return get_named_scenario(name)


def check_inside(scenario: Scenario, points_xy_m: np.ndarray, what: str) -> None:
    """:class:`UserError` unless every point ``(N, 2)`` [m] lies in the scenario's map."""
    radio_map = scenario.radio_map()
    inside = radio_map.contains(points_xy_m)
    if not inside.all():
        x0, x1, y0, y1 = radio_map.extent_m
        bad = points_xy_m[~inside][0]
        raise UserError(
            f"{int((~inside).sum())} {what} outside the {scenario.name!r} map "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m, e.g. ({bad[0]:g}, {bad[1]:g}) m"
        )


def names() -> list[str]:
    """The library's scenario names, as it lists them (the registered ones are the SDL's)."""
    return list(SCENARIOS)


def describe(name: str) -> dict[str, Any]:
    """Area, cell size, altitude, O-RU sites, launch and target areas, S_max of a scenario
    (:meth:`Scenario.to_dict`) and the map's extent; UserError naming the known ones if
    unknown."""
    scenario = get_named_scenario(name)
    return {**scenario.to_dict(), "extent_m": list(scenario.radio_map().extent_m)}


@cache
def candidates(scenario: Scenario, within: Within) -> np.ndarray:
    """Admissible UAV positions ``(C, 2)`` [m]: the free cell centres of the map or of the
    target area (then exactly the environment's)."""
    radio_map = scenario.radio_map()
    if within == "target-area":
        config = EnvConfig(scenario=scenario.name)
        return EpisodeSampler(scenario, radio_map, config).candidates_m
    xs, ys = radio_map.cell_centers_m()
    gx, gy = np.meshgrid(xs, ys)
    free = ~radio_map.nofly
    return np.stack([gx[free], gy[free]], axis=1)


def identify(
    scenario: Scenario, users_xy_m: np.ndarray, within: Within, sinr_threshold_db: float
) -> DemandResult:
    """p* for users ``(M, 2)`` [m] in ``scenario`` (:func:`identify_target`); :class:`UserError`
    if one lies outside its map."""
    check_inside(scenario, users_xy_m, "user(s)")
    altitude_m = scenario.radio_map().altitude_m
    config = DemandConfig(sinr_threshold_db=sinr_threshold_db)
    return identify_target(users_xy_m, candidates(scenario, within), altitude_m, config)


def draw_users(area: Area, seed: int) -> np.ndarray:
    """:data:`USERS_PER_AREA` users ``(M, 2)`` [m] drawn uniformly in ``area``, seeded."""
    return area.sample(np.random.default_rng(seed), (USERS_PER_AREA,))


PLOTTING = threading.Lock()
"""Held while drawing: matplotlib is not thread-safe."""


@cache
def radiomap_png(name: str) -> bytes:
    """PNG of scenario ``name``'s outage map with its O-RU sites and launch and target
    areas, drawn on first request (one at a time: matplotlib is not thread-safe) and kept;
    UserError if unknown."""
    from uavoran.plots import plot_radiomap

    scenario = get_named_scenario(name)
    with PLOTTING, tempfile.TemporaryDirectory(prefix="uavoran-rapp-") as folder:
        path = plot_radiomap(
            scenario.radio_map(), Path(folder) / "radiomap.png", areas=scenario.areas()
        )
        return path.read_bytes()


@cache
def outage_png(name: str) -> bytes:
    """PNG of scenario ``name``'s outage map alone, one pixel per cell, north up
    (:func:`uavoran.plots.outage_image`), made on first request and kept; UserError if
    unknown."""
    from matplotlib.image import imsave

    from uavoran.plots import outage_image

    image = outage_image(get_named_scenario(name).radio_map())
    with PLOTTING:
        buffer = io.BytesIO()
        imsave(buffer, image, format="png")
        return buffer.getvalue()
