"""The map observation of UAVs flying a :class:`~uavoran.env.core.TrajectoryCore`.

Each UAV sees its city's map on the lattice it flies (:class:`LatticeRaster`, one per city and
lattice offset, built on first use), its node on that map, the target in node units and its
last move. Maps are shared, not copied per UAV: :meth:`MapObserver.observe` returns the
distinct (map, target) pairs once and an index per UAV, which is what the planning network
plans over (:class:`uavoran.model.planning.MapBatch`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from uavoran.env.core import TrajectoryCore
from uavoran.env.rasters import LatticeRaster
from uavoran.model.residual import content_key
from uavoran.planner import Planner


@dataclass
class MapObservation:
    """What UAVs see, maps shared.

    Attributes:
        keys: ``M`` strings naming each distinct (raster, target) by content (a plan's cache
            key).
        sources: ``M`` pairs (raster, target [m]) the maps are built from (:meth:`maps`).
        targets: ``(M, 2)`` float32, each map's target in node units ``(b, a)``.
        index: ``(n,)`` int64, each UAV's map.
        nodes: ``(n, 2)`` int64, each UAV's node ``(b, a)``.
        last_move: ``(n,)`` int64, each UAV's last move (-1: none yet).
        tolerance_m: the reach tolerance the target channel marks [m].
    """

    keys: list[str]
    sources: list[tuple[LatticeRaster, np.ndarray]]
    targets: np.ndarray
    index: np.ndarray
    nodes: np.ndarray
    last_move: np.ndarray
    tolerance_m: float

    @cached_property
    def raster_keys(self) -> list[str]:
        """Each map's raster by content, without its target: the key of a fine-tune's
        residual (:func:`uavoran.model.residual.content_key`)."""
        return [content_key(raster.outage, raster.nofly) for raster, _ in self.sources]

    def maps(
        self, which: list[int] | None = None, canvas: tuple[int, int] | None = None
    ) -> np.ndarray:
        """The map channels ``(len(which), 4, H, W)`` float32 of maps ``which`` (all by
        default), on ``canvas`` (default: the smallest that holds them all)."""
        which = list(range(len(self.keys))) if which is None else which
        shape = canvas or tuple(np.max([self.sources[m][0].shape for m in which], axis=0))
        return np.stack(
            [
                self.sources[m][0].channels(self.sources[m][1], self.tolerance_m, shape)
                for m in which
            ]
        )


class MapObserver:
    """Map observations of a core's UAVs (the maps a UAV is given: the core's radio maps)."""

    def __init__(self, core: TrajectoryCore) -> None:
        self.core = core
        self._planners = [Planner(rm, step_m=core.config.step_m) for rm in core.radio_maps]
        self._rasters: dict[tuple, tuple[LatticeRaster, str]] = {}

    def raster(self, city: int, xy_m: np.ndarray) -> tuple[LatticeRaster, str]:
        """The raster of ``city`` through ``xy_m`` and its content digest."""
        planner = self._planners[city]
        lattice = planner.lattice(xy_m)
        key = (city, lattice.origin_xy_m)
        if key not in self._rasters:
            raster = LatticeRaster.through(planner, xy_m)
            digest = hashlib.blake2b(digest_size=12)
            for part in (raster.outage, raster.nofly, np.array(raster.origin_xy_m)):
                digest.update(np.ascontiguousarray(part).tobytes())
            self._rasters[key] = (raster, digest.hexdigest())
        return self._rasters[key]

    def canvas(self) -> tuple[int, int]:
        """A canvas ``(H, W)`` that holds the raster of every city on any lattice it flies
        (a lattice through another start has at most one node more per side)."""
        step = self.core.config.step_m
        shapes = []
        for radio_map in self.core.radio_maps:
            x_min, x_max, y_min, y_max = radio_map.extent_m
            shapes.append((int((y_max - y_min) // step) + 1, int((x_max - x_min) // step) + 1))
        h, w = np.max(shapes, axis=0)
        return int(h), int(w)

    def observe(self, idx: np.ndarray | slice = slice(None)) -> MapObservation:
        """The map observation of the UAVs ``idx``."""
        core = self.core
        pos, target, city = core.pos[idx], core.target[idx], core.city[idx]
        found: dict[str, int] = {}
        keys: list[str] = []
        sources: list[tuple[LatticeRaster, np.ndarray]] = []
        index = np.empty(len(pos), dtype=np.int64)
        nodes = np.empty((len(pos), 2), dtype=np.int64)
        for i, (p, t, c) in enumerate(zip(pos, target, city, strict=True)):
            raster, digest = self.raster(int(c), p)
            key = f"{digest}:{t[0]:.6f},{t[1]:.6f}"
            if key not in found:
                found[key] = len(keys)
                keys.append(key)
                sources.append((raster, t.copy()))
            index[i] = found[key]
            nodes[i] = raster.nodes(p)
        node_targets = np.array(
            [
                [(t[1] - r.origin_xy_m[1]) / r.step_m, (t[0] - r.origin_xy_m[0]) / r.step_m]
                for r, t in sources
            ],
            dtype=np.float32,
        ).reshape(-1, 2)
        return MapObservation(
            keys,
            sources,
            node_targets,
            index,
            nodes,
            core.last_move[idx].copy(),
            core.config.reach_tolerance_m,
        )
