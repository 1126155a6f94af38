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


class MapRasters:
    """The rasters of a few cities' maps (the maps a UAV is given) on the lattices flown, built
    on first use, and map observations of UAVs on them: what :class:`MapObserver` reads off a
    core, and what the xApp builds from the states UAVs send it.

    Args:
        radio_maps: the maps, one per city.
        step_m: the lattice step [m].
    """

    def __init__(self, radio_maps: list, step_m: float) -> None:
        self.radio_maps = list(radio_maps)
        self.step_m = step_m
        self._planners = [Planner(rm, step_m=step_m) for rm in self.radio_maps]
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
        shapes = []
        for radio_map in self.radio_maps:
            x_min, x_max, y_min, y_max = radio_map.extent_m
            shapes.append(
                (int((y_max - y_min) // self.step_m) + 1, int((x_max - x_min) // self.step_m) + 1)
            )
        h, w = np.max(shapes, axis=0)
        return int(h), int(w)

    def observe(
        self,
        pos_xy_m: np.ndarray,
        target_xy_m: np.ndarray,
        city: np.ndarray,
        last_move: np.ndarray,
        tolerance_m: float,
    ) -> MapObservation:
        """The map observation of UAVs at ``pos_xy_m`` ``(n, 2)`` flying to ``target_xy_m``
        ``(n, 2)`` in cities ``city`` ``(n,)``, after moves ``last_move`` ``(n,)`` (-1: none)."""
        found: dict[str, int] = {}
        keys: list[str] = []
        sources: list[tuple[LatticeRaster, np.ndarray]] = []
        index = np.empty(len(pos_xy_m), dtype=np.int64)
        nodes = np.empty((len(pos_xy_m), 2), dtype=np.int64)
        for i, (p, t, c) in enumerate(zip(pos_xy_m, target_xy_m, city, strict=True)):
            raster, digest = self.raster(int(c), p)
            key = f"{digest}:{t[0]:.6f},{t[1]:.6f}"
            if key not in found:
                found[key] = len(keys)
                keys.append(key)
                sources.append((raster, np.array(t, dtype=np.float64)))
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
            np.asarray(last_move, dtype=np.int64).copy(),
            tolerance_m,
        )


class MapObserver:
    """Map observations of a core's UAVs (the maps a UAV is given: the core's radio maps)."""

    def __init__(self, core: TrajectoryCore) -> None:
        self.core = core
        self.rasters = MapRasters(core.radio_maps, core.config.step_m)

    def raster(self, city: int, xy_m: np.ndarray) -> tuple[LatticeRaster, str]:
        """The raster of ``city`` through ``xy_m`` and its content digest."""
        return self.rasters.raster(city, xy_m)

    def canvas(self) -> tuple[int, int]:
        """A canvas ``(H, W)`` that holds the raster of every city on any lattice it flies."""
        return self.rasters.canvas()

    def observe(self, idx: np.ndarray | slice = slice(None)) -> MapObservation:
        """The map observation of the UAVs ``idx``."""
        core = self.core
        return self.rasters.observe(
            core.pos[idx],
            core.target[idx],
            core.city[idx],
            core.last_move[idx],
            core.config.reach_tolerance_m,
        )
