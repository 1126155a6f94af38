"""The :class:`RadioMap` type: SINR and outage probability on a regular grid at one altitude."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.errors import UserError


@dataclass
class RadioMap:
    """SINR [dB] and outage probability on a regular ``ny x nx`` grid at one UAV altitude.

    Cell ``(iy, ix)`` has its centre at ``origin_m + (ix + 0.5, iy + 0.5) * cell_size_m``, so
    the map covers ``[x0, x0 + nx * cell_size_m] x [y0, y0 + ny * cell_size_m]``. Row index is
    y, column index is x (``array[iy, ix]``), as in an image with the origin at the bottom left.

    Attributes:
        sinr_db: SINR of the serving sector [dB], shape ``(ny, nx)``.
        outage: outage probability in [0, 1], shape ``(ny, nx)``.
        cell_size_m: side of a square grid cell [m].
        origin_m: ``(x0, y0)``, the lower-left corner of the grid [m].
        altitude_m: UAV altitude the map was computed at [m].
        name: a short name (scenario or file stem).
        meta: free-form JSON-able metadata (source, scene, transmitters, frequency...).
        building_height_m: optional roof height per cell [m]; cells whose roof reaches the
            UAV altitude are no-fly cells.
    """

    sinr_db: np.ndarray
    outage: np.ndarray
    cell_size_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)
    altitude_m: float = 100.0
    name: str = "radiomap"
    meta: dict[str, Any] = field(default_factory=dict)
    building_height_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.sinr_db = np.asarray(self.sinr_db, dtype=np.float32)
        self.outage = np.asarray(self.outage, dtype=np.float32)
        self.origin_m = (float(self.origin_m[0]), float(self.origin_m[1]))
        self.cell_size_m = float(self.cell_size_m)
        self.altitude_m = float(self.altitude_m)
        if self.sinr_db.ndim != 2 or self.sinr_db.shape != self.outage.shape:
            raise UserError(
                f"radio map {self.name!r}: sinr_db {self.sinr_db.shape} and outage "
                f"{self.outage.shape} must be 2-D arrays of the same shape"
            )
        if self.building_height_m is not None:
            self.building_height_m = np.asarray(self.building_height_m, dtype=np.float32)
            if self.building_height_m.shape != self.shape:
                raise UserError(
                    f"radio map {self.name!r}: building_height_m {self.building_height_m.shape}"
                    f" does not match the grid {self.shape}"
                )
        if self.cell_size_m <= 0:
            raise UserError(f"radio map {self.name!r}: cell_size_m must be > 0")
        if not np.all(np.isfinite(self.outage)) or self.outage.min() < 0 or self.outage.max() > 1:
            raise UserError(f"radio map {self.name!r}: outage must be finite and in [0, 1]")

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return self.outage.shape  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent of the map ``(width_m, height_m)``."""
        ny, nx = self.shape
        return nx * self.cell_size_m, ny * self.cell_size_m

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` [m], as matplotlib's ``imshow(extent=...)`` wants."""
        w, h = self.size_m
        x0, y0 = self.origin_m
        return x0, x0 + w, y0, y0 + h

    @property
    def area_km2(self) -> float:
        """Area covered by the map [km^2]."""
        w, h = self.size_m
        return w * h / 1e6

    @property
    def nofly(self) -> np.ndarray:
        """Boolean ``(ny, nx)`` mask of cells the UAV cannot enter (roof at or above it)."""
        if self.building_height_m is None:
            return np.zeros(self.shape, dtype=bool)
        return self.building_height_m >= self.altitude_m

    def cell_centers_m(self) -> tuple[np.ndarray, np.ndarray]:
        """x and y coordinates of the cell centres [m]: arrays of length ``nx`` and ``ny``."""
        ny, nx = self.shape
        x0, y0 = self.origin_m
        xs = x0 + (np.arange(nx) + 0.5) * self.cell_size_m
        ys = y0 + (np.arange(ny) + 0.5) * self.cell_size_m
        return xs, ys

    def contains(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point ``(..., 2)`` [m] lies inside the map."""
        xy = np.asarray(xy_m, dtype=np.float64)
        x_min, x_max, y_min, y_max = self.extent_m
        return (
            (xy[..., 0] >= x_min)
            & (xy[..., 0] < x_max)
            & (xy[..., 1] >= y_min)
            & (xy[..., 1] < y_max)
        )

    def to_cell(self, xy_m: np.ndarray) -> np.ndarray:
        """Cells ``(..., 2)`` as ``(iy, ix)`` of points ``(..., 2)`` [m], clipped to the grid."""
        xy = np.asarray(xy_m, dtype=np.float64)
        ny, nx = self.shape
        ix = np.floor((xy[..., 0] - self.origin_m[0]) / self.cell_size_m).astype(np.int64)
        iy = np.floor((xy[..., 1] - self.origin_m[1]) / self.cell_size_m).astype(np.int64)
        return np.stack([np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)], axis=-1)

    def to_xy(self, cells: np.ndarray) -> np.ndarray:
        """Centres ``(..., 2)`` [m] of cells given as ``(iy, ix)``."""
        c = np.asarray(cells)
        x = self.origin_m[0] + (c[..., 1] + 0.5) * self.cell_size_m
        y = self.origin_m[1] + (c[..., 0] + 0.5) * self.cell_size_m
        return np.stack([x, y], axis=-1)

    def outage_at(self, xy_m: np.ndarray) -> np.ndarray:
        """Outage probability at points ``(..., 2)`` [m] (nearest cell)."""
        cells = self.to_cell(xy_m)
        return self.outage[cells[..., 0], cells[..., 1]]

    # ------------------------------------------------------------------ statistics
    def stats(self) -> dict[str, Any]:
        """Summary figures: shape, coverage fraction (outage < 0.5), mean outage and more."""
        free = ~self.nofly
        out = self.outage[free]
        return {
            "name": self.name,
            "shape": list(self.shape),
            "cell_size_m": self.cell_size_m,
            "size_m": list(self.size_m),
            "altitude_m": self.altitude_m,
            "coverage_fraction": float(np.mean(out < 0.5)),
            "mean_outage": float(np.mean(out)),
            "median_outage": float(np.median(out)),
            "p10_outage": float(np.percentile(out, 10)),
            "p90_outage": float(np.percentile(out, 90)),
            "mean_sinr_db": float(np.mean(self.sinr_db[free])),
            "nofly_fraction": float(np.mean(self.nofly)),
        }

    # ------------------------------------------------------------------ persistence
    def _arrays(self) -> dict[str, Any]:
        # arrays and numpy scalars; Any, since mypy matches a ** dict given to np.savez against
        # its allow_pickle keyword too
        arrays: dict[str, Any] = {
            "sinr_db": self.sinr_db,
            "outage": self.outage,
            "cell_size_m": np.float64(self.cell_size_m),
            "origin_m": np.asarray(self.origin_m, dtype=np.float64),
            "altitude_m": np.float64(self.altitude_m),
            "name": np.array(self.name),
            "meta_json": np.array(json.dumps(self.meta, sort_keys=True)),
        }
        if self.building_height_m is not None:
            arrays["building_height_m"] = self.building_height_m
        return arrays

    def save(self, path: str | Path) -> Path:
        """Write the map to a ``.npz`` file (no pickle); returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **self._arrays())
        return path

    def to_npz_bytes(self) -> bytes:
        """The content of the ``.npz`` file :meth:`save` writes."""
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **self._arrays())
        return buffer.getvalue()

    @classmethod
    def load(cls, path: str | Path) -> RadioMap:
        """Read a map written by :meth:`save`; a clear :class:`UserError` if it is not one."""
        path = Path(path)
        if not path.is_file():
            raise UserError(f"radio map file not found: {path}")
        return cls._read(path, str(path), path.stem)

    @classmethod
    def from_npz_bytes(cls, data: bytes, what: str = "radio map") -> RadioMap:
        """The map of a ``.npz`` file's content (:meth:`to_npz_bytes`, or a file :meth:`save`
        wrote); a clear :class:`UserError` naming ``what`` if it is not one."""
        if not data.startswith(b"PK"):  # else numpy reads it as a .npy or pickle
            raise UserError(f"{what} is not a .npz file (a zip archive)")
        return cls._read(io.BytesIO(data), what, "radiomap")

    @classmethod
    def _read(cls, source: Path | io.BytesIO, what: str, default_name: str) -> RadioMap:
        try:
            with np.load(source, allow_pickle=False) as data:
                missing = {"sinr_db", "outage", "cell_size_m"} - set(data.files)
                if missing:
                    raise UserError(f"{what} is not a radio map: missing {sorted(missing)}")
                return cls(
                    sinr_db=data["sinr_db"],
                    outage=data["outage"],
                    cell_size_m=float(data["cell_size_m"]),
                    origin_m=tuple(data["origin_m"]) if "origin_m" in data else (0.0, 0.0),
                    altitude_m=float(data["altitude_m"]) if "altitude_m" in data else 100.0,
                    name=str(data["name"]) if "name" in data else default_name,
                    meta=json.loads(str(data["meta_json"])) if "meta_json" in data else {},
                    building_height_m=data.get("building_height_m"),
                )
        except UserError:
            raise
        except Exception as exc:  # zip/npy format errors from numpy
            raise UserError(f"{what} is not a readable .npz radio map: {exc}") from exc
