"""A city's map on the lattice a flight flies: one raster cell per lattice node.

A flight from ``start`` visits only ``start + step_m * (a, b)``, so its map is the radio map
sampled at those nodes (the cell each node lies in, as the environment's step and the planner
read it): 10 m maps give one node per cell, 5 m maps one per 2 x 2 cells. What the planning
network sees and what the exact teacher solves are both on this raster, so a value at a node
is the value of a position the UAV can be at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavoran.planner import Planner
from uavoran.radio.radiomap import RadioMap

GOAL_SLACK_M = 1e-9
"""Slack on the inclusive reach test ``distance <= tolerance`` against rounding."""
CHANNELS = ("outage", "nofly", "target", "valid")
"""The map observation's channels: outage probability, no-fly (1 outside the map too), the
goal nodes (within reach of the target), and the nodes that lie in the map."""


@dataclass(frozen=True)
class LatticeRaster:
    """The map of one city on one lattice.

    Attributes:
        origin_xy_m: position of node ``(0, 0)`` [m].
        step_m: lattice spacing [m].
        outage: outage probability per node, ``(H, W)`` float32.
        nofly: no-fly nodes, ``(H, W)`` bool.
    """

    origin_xy_m: tuple[float, float]
    step_m: float
    outage: np.ndarray
    nofly: np.ndarray

    @classmethod
    def through(cls, planner: Planner, start_xy_m: np.ndarray) -> LatticeRaster:
        """The raster of the lattice through ``start_xy_m`` (the planner caches one per offset)."""
        lattice = planner.lattice(np.asarray(start_xy_m, dtype=np.float64))
        return cls(
            origin_xy_m=lattice.origin_xy_m,
            step_m=lattice.step_m,
            outage=lattice.outage.astype(np.float32),
            nofly=lattice.blocked.copy(),
        )

    @classmethod
    def of(cls, radio_map: RadioMap, start_xy_m: np.ndarray, step_m: float) -> LatticeRaster:
        """The raster of ``radio_map`` on the lattice through ``start_xy_m``."""
        return cls.through(Planner(radio_map, step_m=step_m), start_xy_m)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``: nodes along y and x."""
        return self.outage.shape  # type: ignore[return-value]

    def nodes(self, xy_m: np.ndarray) -> np.ndarray:
        """The nearest node ``(..., 2)`` as ``(b, a)`` (int64, not clipped) of points [m]."""
        xy = np.asarray(xy_m, dtype=np.float64)
        a = np.rint((xy[..., 0] - self.origin_xy_m[0]) / self.step_m)
        b = np.rint((xy[..., 1] - self.origin_xy_m[1]) / self.step_m)
        return np.stack([b, a], axis=-1).astype(np.int64)

    def node_xy_m(self) -> tuple[np.ndarray, np.ndarray]:
        """x ``(W,)`` and y ``(H,)`` of the nodes [m]."""
        h, w = self.shape
        return (
            self.origin_xy_m[0] + self.step_m * np.arange(w),
            self.origin_xy_m[1] + self.step_m * np.arange(h),
        )

    def target_distance_m(self, target_xy_m: np.ndarray, metric: str) -> np.ndarray:
        """Distance ``(H, W)`` from every node to the target [m], "manhattan" or "euclidean"."""
        xs, ys = self.node_xy_m()
        dx = np.abs(xs[None, :] - float(target_xy_m[0]))
        dy = np.abs(ys[:, None] - float(target_xy_m[1]))
        return dx + dy if metric == "manhattan" else np.hypot(dx, dy)

    def goal(self, target_xy_m: np.ndarray, tolerance_m: float) -> np.ndarray:
        """Free nodes within ``tolerance_m`` of the target ``(H, W)`` bool: entering one ends
        the flight."""
        near = self.target_distance_m(target_xy_m, "euclidean") <= tolerance_m + GOAL_SLACK_M
        return near & ~self.nofly

    def channels(
        self, target_xy_m: np.ndarray, tolerance_m: float, shape: tuple[int, int] | None = None
    ) -> np.ndarray:
        """The map observation ``(4, *shape)`` float32 (:data:`CHANNELS`), the raster in its
        lower-left corner and the rest of ``shape`` outside the map (no-fly, not valid)."""
        h, w = self.shape
        shape = shape or (h, w)
        if shape[0] < h or shape[1] < w:
            raise ValueError(f"raster {self.shape} does not fit the canvas {shape}")
        out = np.zeros((len(CHANNELS), *shape), dtype=np.float32)
        out[1] = 1.0
        out[0, :h, :w] = self.outage
        out[1, :h, :w] = self.nofly
        out[2, :h, :w] = self.goal(target_xy_m, tolerance_m)
        out[3, :h, :w] = 1.0
        return out
