"""Import of Remcom Wireless InSite receiver-grid ``.p2m`` files as a :class:`RadioMap`.

Wireless InSite writes one ``.p2m`` file per transmitter and receiver set. A receiver-grid
power file looks like::

    # Receiver Set:Rx grid
    #   Rx#      X(m)          Y(m)         Z(m)     Distance(m)   Power(dBm)   Phase(Deg)
    1  -1.00000e+02  -1.00000e+02  1.00000e+02  2.31e+02  -7.12e+01  1.34e+02
    2  -9.50000e+01  -1.00000e+02  1.00000e+02  2.29e+02  -2.50e+02  0.00e+00
    ...

a ``#`` comment header of any length, possibly a line holding only the number of points,
then one whitespace-separated row ``id x y z distance power_dBm phase_deg`` per receiver.
A SINR-type file has rows ``id x y z distance sinr_dB`` instead. Receivers no ray reached
are either missing rows or rows with a value <= -250 (Wireless InSite writes -250 dBm);
both are gaps.

:func:`import_p2m` turns one power file per transmitter (all on the same receiver grid)
into SINR = best transmitter / (sum of the others + noise), or takes a single SINR file,
fills the gaps by spatial interpolation over the receivers around them, optionally
rescales or resamples the grid, and converts SINR to outage probability
(:mod:`uavoran.radio.conversion`).

Geometry of the resulting map: every receiver is the centre of one cell, so the receiver
grid's lower-left corner is ``(x_min - dx / 2, y_min - dy / 2)`` in scene coordinates. The
map is shifted so that this corner is at ``(0, 0)`` (``origin_m = (0, 0)``); the corner's
scene coordinates are kept in ``meta["scene_origin_m"]``.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.errors import UserError
from uavoran.radio.conversion import (
    INTERPOLATION,
    fill_gaps_interpolated,
    rescale_grid,
    sinr_to_outage,
)
from uavoran.radio.radiomap import RadioMap

#: Values at or below this level [dBm or dB] mark a receiver no path reached.
NO_PATH_LEVEL: float = -250.0

#: Accepted ``kind`` values: detect, received power [dBm], SINR [dB].
MAX_CELLS = 25_000_000
"""The most cells an imported radio map may have (a 5,000 x 5,000 grid: 0.2 GB per float64
layer); a smaller cell past it is refused before the grid is made."""
KINDS: tuple[str, ...] = ("auto", "power", "sinr")

_MAX_CELLS = 50_000_000  # a receiver grid larger than this is a mis-inferred spacing

_COLUMNS = ("x", "y", "z", "distance", "value", "phase")

_SINR_WORD = re.compile(r"\bsinr\b", re.IGNORECASE)
_POWER_WORD = re.compile(r"\bpower\b", re.IGNORECASE)


@dataclass
class P2mGrid:
    """The receivers of one ``.p2m`` file, in file order.

    Attributes:
        ids: receiver numbers (the ``Rx#`` column), shape ``(n,)``.
        x_m, y_m, z_m: receiver coordinates in the scene [m], shape ``(n,)``.
        values: received power [dBm] (``kind == "power"``) or SINR [dB] (``kind == "sinr"``),
            shape ``(n,)``; NaN where the file flags "no path" (value <= -250).
        kind: ``"power"`` or ``"sinr"``.
        distance_m: the distance column [m], shape ``(n,)``.
        path: the file read.
        header: the ``#`` comment lines, without the leading ``#``.
        resolution_m: unit of the last printed digit of the x and y columns [m] (the
            coordinate noise the gridding tolerates).
    """

    ids: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    values: np.ndarray
    kind: str
    distance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path: Path = Path()
    header: list[str] = field(default_factory=list)
    resolution_m: float = 0.0

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def valid(self) -> np.ndarray:
        """Boolean ``(n,)`` mask of receivers some path reached."""
        return np.isfinite(self.values)


@dataclass(frozen=True)
class GriddedPoints:
    """Scattered points placed on a regular grid (see :func:`grid_from_points`).

    Attributes:
        values: ``(ny, nx)`` array, ``values[iy, ix]``; NaN where no point falls.
        x_m: x coordinates of the grid columns (the points' positions) [m], shape ``(nx,)``.
        y_m: y coordinates of the grid rows [m], shape ``(ny,)``.
        spacing_m: ``(dx, dy)`` [m]; an entry is NaN when that axis has one coordinate only.
        index: ``(n, 2)`` ``(iy, ix)`` cell of every input point.
    """

    values: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    spacing_m: tuple[float, float]
    index: np.ndarray


@dataclass(frozen=True)
class _Axis:
    """A regular lattice ``start + k * step``, ``k = 0 .. n - 1`` [m] (step NaN when n == 1)."""

    start: float
    step: float
    n: int

    @property
    def coords(self) -> np.ndarray:
        step = 0.0 if self.n == 1 else self.step
        return self.start + np.arange(self.n) * step


# ---------------------------------------------------------------------- reading


def _parse_float(token: str, where: str, column: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise UserError(f"{where}: {column} {token!r} is not a number") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: {column} is {token!r}; every value must be a finite number")
    return value


def _parse_int(token: str, where: str) -> int:
    try:
        return int(token)
    except ValueError:
        pass
    value = _parse_float(token, where, "receiver id")
    if not value.is_integer():
        raise UserError(f"{where}: receiver id {token!r} is not an integer")
    return int(value)


def read_p2m(path: str | Path, kind: str = "auto") -> P2mGrid:
    """Read one Wireless InSite receiver-grid ``.p2m`` file.

    Args:
        path: the file.
        kind: ``"power"`` (rows ``id x y z distance power_dBm phase_deg``), ``"sinr"`` (rows
            ``id x y z distance sinr_dB``), or ``"auto"``: SINR when a header line mentions
            SINR or the rows have 6 columns, power when they have 7. An explicit kind wins
            over the detection; the value is always the 6th column, so a 7th column in a
            SINR file and a missing phase column in a power file are accepted.

    Returns:
        the receivers in file order; values <= -250 ("no path") become NaN.

    Raises:
        UserError: missing or unreadable file, no receiver rows, a row with the wrong number
            of columns or a non-number, NaN/inf values, duplicate receiver ids, or a point
            count line that does not match the rows.
    """
    if kind not in KINDS:
        raise UserError(f"unknown .p2m kind {kind!r}; use one of {', '.join(KINDS)}")
    path = Path(path)
    if not path.exists():
        raise UserError(f".p2m file not found: {path}")
    if not path.is_file():
        raise UserError(f"{path} is not a file (a .p2m receiver-grid file was expected)")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise UserError(f"cannot read .p2m file {path}: {exc}") from exc

    header: list[str] = []
    declared: tuple[int, int] | None = None  # (count, line number)
    ncols: int | None = None
    rows: list[tuple[int, float, float, float, float, float]] = []
    first_line: dict[int, int] = {}
    coord_tokens: set[str] = set()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            header.append(line[1:].strip())
            continue
        where = f"{path}:{lineno}"
        tokens = line.split()
        if len(tokens) == 1 and not rows and declared is None:
            try:
                count = int(tokens[0])
            except ValueError:
                raise UserError(
                    f"{where}: expected the number of points or a receiver row "
                    f"'id x y z distance value ...', got {line[:60]!r}"
                ) from None
            if count < 0:
                raise UserError(f"{where}: negative number of points {count}")
            declared = (count, lineno)
            continue
        if ncols is None:
            if len(tokens) not in (6, 7):
                raise UserError(
                    f"{where}: a receiver row has 7 columns 'id x y z distance power_dBm "
                    f"phase_deg' (power) or 6 'id x y z distance sinr_dB' (SINR), "
                    f"found {len(tokens)}"
                )
            ncols = len(tokens)
        elif len(tokens) != ncols:
            raise UserError(
                f"{where}: wrong number of columns: {len(tokens)}, the rows above have {ncols}"
            )
        try:  # fast path; the slow one names the bad column
            rx_id = int(tokens[0])
            nums = [float(t) for t in tokens[1:]]
        except ValueError:
            rx_id = _parse_int(tokens[0], where)
            nums = [_parse_float(t, where, c) for t, c in zip(tokens[1:], _COLUMNS, strict=False)]
        if not all(map(math.isfinite, nums)):
            nums = [_parse_float(t, where, c) for t, c in zip(tokens[1:], _COLUMNS, strict=False)]
        if rx_id in first_line:
            raise UserError(
                f"{where}: receiver id {rx_id} appears twice (first on line {first_line[rx_id]})"
            )
        first_line[rx_id] = lineno
        rows.append((rx_id, nums[0], nums[1], nums[2], nums[3], nums[4]))
        coord_tokens.add(tokens[1])
        coord_tokens.add(tokens[2])

    if not rows:
        raise UserError(f"{path}: no receiver rows (empty file or header only)")
    if declared is not None and declared[0] != len(rows):
        raise UserError(
            f"{path}:{declared[1]}: the header says {declared[0]} points but the file has "
            f"{len(rows)} receiver rows (truncated file?)"
        )
    assert ncols is not None
    resolution = max(_resolution(t) for t in coord_tokens)
    mentions_sinr = any(_SINR_WORD.search(h) for h in header)
    mentions_power = any(_POWER_WORD.search(h) for h in header)
    if kind == "auto":
        kind = "sinr" if mentions_sinr or ncols == 6 else "power"
    elif kind == "sinr" and mentions_power and not mentions_sinr:
        raise UserError(
            f"{path}: --kind sinr, but its header names a power column: give --kind power "
            "(one file per transmitter) or auto"
        )
    elif kind == "power" and mentions_sinr:
        raise UserError(
            f"{path}: --kind power, but its header names SINR: give --kind sinr or auto"
        )

    data = np.asarray([r[1:] for r in rows], dtype=np.float64)
    values = data[:, 4].copy()
    values[values <= NO_PATH_LEVEL] = np.nan
    return P2mGrid(
        ids=np.asarray([r[0] for r in rows], dtype=np.int64),
        x_m=data[:, 0].copy(),
        y_m=data[:, 1].copy(),
        z_m=data[:, 2].copy(),
        values=values,
        kind=kind,
        distance_m=data[:, 3].copy(),
        path=path,
        header=header,
        resolution_m=resolution,
    )


# ---------------------------------------------------------------------- gridding


def _default_tol(coords: np.ndarray, resolution_m: float = 0.0) -> float:
    """Coordinates closer than this [m] are one grid line: printing and float noise.

    ``1.5 * resolution_m`` (two prints of one value differ by up to one unit of the last
    printed digit), at least ``1e-7`` of the largest magnitude (float32 noise) and ``1e-6`` of
    the span.
    """
    c = np.asarray(coords, dtype=np.float64)
    magnitude = max(1.0, float(np.max(np.abs(c))))
    span = max(1.0, float(np.ptp(c)))
    return max(1.5 * resolution_m, 1e-7 * magnitude, 1e-6 * span)


def _resolution(token: str) -> float:
    """Unit of the last printed digit of a number token [same unit as the number]."""
    mantissa, _, exponent = token.lower().partition("e")
    _, dot, decimals = mantissa.partition(".")
    try:
        exp = int(exponent) if exponent else 0
    except ValueError:
        return 0.0
    return 10.0 ** (exp - (len(decimals) if dot else 0))


def _infer_axis(
    coords: np.ndarray, tol_m: float | None, what: str, resolution_m: float = 0.0
) -> _Axis:
    """The regular lattice the coordinates lie on; UserError when they do not."""
    c = np.sort(np.asarray(coords, dtype=np.float64))
    tol = _default_tol(c, resolution_m) if tol_m is None else float(tol_m)
    # merge coordinates that differ by float noise only
    breaks = np.flatnonzero(np.diff(c) > tol) + 1
    lines = np.array([g.mean() for g in np.split(c, breaks)])
    if lines.size == 1:
        return _Axis(float(lines[0]), math.nan, 1)
    diffs = np.diff(lines)
    smallest = float(diffs.min())
    step = float(np.median(diffs[diffs < 1.5 * smallest]))
    for _ in range(2):  # refine over the whole span (exact for noise-free coordinates)
        k = np.round((lines - lines[0]) / step)
        step = float((lines[-1] - lines[0]) / k[-1])
    start = float(np.median(lines - k * step))
    resid = np.abs(lines - (start + k * step))
    bad = int(np.argmax(resid))
    if resid[bad] > 0.25 * step:
        raise UserError(
            f"{what}: the {c.size} coordinates are not on a regular grid: {lines[bad]:.6g} m is "
            f"{resid[bad]:.3g} m off the lattice of spacing {step:.6g} m from {start:.6g} m"
        )
    return _Axis(start, step, int(k[-1]) + 1)


def _snap(coords: np.ndarray, axis: _Axis) -> np.ndarray:
    if axis.n == 1:
        return np.zeros(np.shape(coords), dtype=np.int64)
    return np.round((np.asarray(coords, dtype=np.float64) - axis.start) / axis.step).astype(
        np.int64
    )


def _place(
    x_m: np.ndarray,
    y_m: np.ndarray,
    values: np.ndarray,
    x_axis: _Axis,
    y_axis: _Axis,
    what: str,
) -> tuple[np.ndarray, np.ndarray]:
    """Put points on the lattice: ``(grid (ny, nx) with NaN where empty, (n, 2) (iy, ix))``."""
    ix = _snap(x_m, x_axis)
    iy = _snap(y_m, y_axis)
    if x_axis.n * y_axis.n > _MAX_CELLS:
        raise UserError(
            f"{what}: the inferred receiver grid has {y_axis.n} x {x_axis.n} cells for "
            f"{len(values)} points; the coordinates do not look like one regular grid"
        )
    grid = np.full((y_axis.n, x_axis.n), np.nan)
    flat = iy * x_axis.n + ix
    _, first, counts = np.unique(flat, return_index=True, return_counts=True)
    if np.any(counts > 1):
        j = int(first[np.argmax(counts > 1)])
        raise UserError(
            f"{what}: several receivers at the same position x = {x_m[j]:.6g} m, "
            f"y = {y_m[j]:.6g} m (one receiver grid at one height is expected)"
        )
    grid[iy, ix] = values
    return grid, np.stack([iy, ix], axis=-1)


def grid_from_points(
    x_m: Sequence[float] | np.ndarray,
    y_m: Sequence[float] | np.ndarray,
    values: Sequence[float] | np.ndarray,
    *,
    tol_m: float | None = None,
    what: str = "receiver points",
) -> GriddedPoints:
    """Place scattered points on the regular grid their coordinates span.

    The spacing along x and y is inferred from the distinct x and y coordinates (those
    closer than ``tol_m`` are one grid line; by default the larger of ``1e-7`` of the largest
    coordinate magnitude and ``1e-6`` of the span, i.e. float noise) and refined over the
    whole span; missing grid lines (whole rows or columns without a point) are allowed, points
    more than a quarter spacing off the lattice are not. Grid cells no point falls in are NaN.

    Args:
        x_m, y_m: point coordinates [m], shape ``(n,)``.
        values: the value at each point, shape ``(n,)``.
        tol_m: coordinate noise tolerance [m] (None: automatic).
        what: how to name the points in error messages (e.g. the file).

    Raises:
        UserError: no points, arrays of different lengths, non-finite coordinates, points
            off a regular lattice (more than a quarter spacing), or two points in one cell.
    """
    x = np.asarray(x_m, dtype=np.float64).ravel()
    y = np.asarray(y_m, dtype=np.float64).ravel()
    v = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise UserError(f"{what}: no points to grid")
    if not (x.size == y.size == v.size):
        raise UserError(
            f"{what}: x ({x.size}), y ({y.size}) and values ({v.size}) differ in length"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise UserError(f"{what}: coordinates must be finite numbers")
    x_axis = _infer_axis(x, tol_m, f"{what} (x)")
    y_axis = _infer_axis(y, tol_m, f"{what} (y)")
    grid, index = _place(x, y, v, x_axis, y_axis, what)
    return GriddedPoints(grid, x_axis.coords, y_axis.coords, (x_axis.step, y_axis.step), index)


def _check_same_grid(grids: list[P2mGrid]) -> None:
    """UserError unless all files hold receivers of one grid (same lattice, same ids)."""
    ref = grids[0]
    ref_axes = [
        _infer_axis(ref.x_m, None, f"{ref.path} (x)", ref.resolution_m),
        _infer_axis(ref.y_m, None, f"{ref.path} (y)", ref.resolution_m),
    ]
    steps = [a.step for a in ref_axes if a.n > 1]
    for g in grids[1:]:
        for coords, ref_axis, name in zip((g.x_m, g.y_m), ref_axes, "xy", strict=True):
            own = _infer_axis(coords, None, f"{g.path} ({name})", g.resolution_m)
            if (
                own.n > 1
                and ref_axis.n > 1
                and not math.isclose(own.step, ref_axis.step, rel_tol=1e-3)
            ):
                raise UserError(
                    f"{g.path} and {ref.path} are not on one receiver grid: {name} spacing "
                    f"{own.step:.6g} m vs {ref_axis.step:.6g} m"
                )
            step = ref_axis.step if ref_axis.n > 1 else own.step
            if math.isnan(step):
                continue
            shift = (own.start - ref_axis.start) / step
            if abs(shift - round(shift)) > 0.25:
                raise UserError(
                    f"{g.path} and {ref.path} are not on one receiver grid: {name} coordinates "
                    f"offset by {own.start - ref_axis.start:.6g} m (spacing {step:.6g} m)"
                )
            steps.append(step)
        tol = 0.25 * min(steps) if steps else 1e-3
        _, j_ref, k_own = np.intersect1d(ref.ids, g.ids, assume_unique=True, return_indices=True)
        a = np.stack([ref.x_m[j_ref], ref.y_m[j_ref], ref.z_m[j_ref]], axis=-1)
        b = np.stack([g.x_m[k_own], g.y_m[k_own], g.z_m[k_own]], axis=-1)
        off = np.max(np.abs(a - b), axis=-1) > tol if a.size else np.zeros(0, bool)
        if off.any():
            i = int(np.argmax(off))
            (ax, ay, az), (bx, by, bz) = a[i], b[i]
            raise UserError(
                f"{g.path}: receiver {int(g.ids[k_own[i]])} is at ({bx:.6g}, {by:.6g}, "
                f"{bz:.6g}) m but at ({ax:.6g}, {ay:.6g}, {az:.6g}) m in {ref.path}"
                f" (the files must share one receiver grid)"
            )


# ---------------------------------------------------------------------- import


def _positive(value: Any, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(out) and out > 0):
        raise UserError(f"{name} must be a finite number > 0, got {value!r}")
    return out


def _finite(value: Any, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise UserError(f"{name} must be a finite number, got {value!r}")
    return out


def _default_name(paths: list[Path]) -> str:
    stems = [p.stem for p in paths]
    if len(stems) == 1:
        return stems[0]
    prefix = stems[0]
    for s in stems[1:]:
        while not s.startswith(prefix):
            prefix = prefix[:-1]
    prefix = prefix.rstrip("._- ")
    return prefix or stems[0]


def import_p2m(
    paths: Sequence[str | Path],
    *,
    kind: str = "auto",
    noise_dbm: float | None = -95.0,
    threshold_db: float = 0.0,
    k_factor_db: float | None = None,
    area_m: tuple[float, float] | None = None,
    cell_size_m: float | None = None,
    altitude_m: float | None = None,
    name: str | None = None,
) -> RadioMap:
    """Build a :class:`RadioMap` from Wireless InSite receiver-grid ``.p2m`` files.

    Args:
        paths: one received-power file per transmitter (all on one receiver grid), or a
            single SINR file.
        kind: ``"auto"``, ``"power"`` or ``"sinr"`` for every file (see :func:`read_p2m`).
        noise_dbm: noise power at the receiver [dBm] added to the interference of power
            files; None gives the SIR (then a transmitter without interferer at a cell sees
            an interference floor of -250 dBm, Wireless InSite's "no path" level). Unused
            for a SINR file.
        threshold_db: SINR outage threshold [dB].
        k_factor_db: Rician K factor of the small-scale fading [dB]; None: Rayleigh.
        area_m: ``(width, height)`` [m] the grid is rescaled to, as the paper rescaled its
            192 x 126 Ottawa grid to the 960 x 630 m area; the cell size is then
            ``cell_size_m`` if given, else ``width / nx`` when that equals ``height / ny``,
            else the side keeping the number of cells (``sqrt(width * height / (nx * ny))``);
            the map has ``round(height / cell) x round(width / cell)`` cells.
        cell_size_m: cell side [m]. Without ``area_m`` the receiver grid's own extent
            (``nx * dx`` by ``ny * dy``) is resampled to this cell size. Without either,
            the cells are the receiver spacing, which must then be equal along x and y.
        altitude_m: UAV altitude of the map [m]; None: the median receiver height (z).
        name: map name; None: the file stem (common prefix of the stems for several files).

    Returns:
        the map, with ``origin_m = (0, 0)`` at the receiver grid's lower-left corner (a
        receiver is a cell centre), SINR gaps (missing receivers, and receivers no
        transmitter reached) filled by spatial interpolation
        (:func:`~uavoran.radio.conversion.fill_gaps_interpolated`) before any rescaling,
        bilinear rescaling of the SINR [dB], and outage from
        :func:`~uavoran.radio.conversion.sinr_to_outage`. ``meta`` holds
        ``source``, ``files``, ``kind``, ``noise_dbm``, ``gap_fraction`` (of the receiver
        grid's cells), ``gaps_filled`` (how many cells had no receiver row, how many had no
        transmitter reaching them, and how they were filled), ``transmitters``, and also
        ``scene_origin_m`` (the corner in scene coordinates), ``receiver_grid_shape``
        ``[ny, nx]`` and ``receiver_spacing_m``.

    Raises:
        UserError: bad options, unreadable or malformed files, files of different grids or
            kinds, several SINR files, or no cell reached by any transmitter.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    files = [Path(p) for p in paths]
    if not files:
        raise UserError("no .p2m file given")
    if kind not in KINDS:
        raise UserError(f"unknown .p2m kind {kind!r}; use one of {', '.join(KINDS)}")
    noise = None if noise_dbm is None else _finite(noise_dbm, "noise_dbm")
    threshold = _finite(threshold_db, "threshold_db")
    k_factor = None if k_factor_db is None else _finite(k_factor_db, "k_factor_db")
    cell = None if cell_size_m is None else _positive(cell_size_m, "cell_size_m")
    area: tuple[float, float] | None = None
    if area_m is not None:
        if isinstance(area_m, str) or len(area_m) != 2:
            raise UserError(f"area_m must be (width, height) in metres, got {area_m!r}")
        area = (_positive(area_m[0], "area width"), _positive(area_m[1], "area height"))
    altitude = None if altitude_m is None else _finite(altitude_m, "altitude_m")

    grids = [read_p2m(p, kind=kind) for p in files]
    kinds = {g.kind for g in grids}
    if len(kinds) > 1:
        listing = ", ".join(f"{g.path.name}: {g.kind}" for g in grids)
        raise UserError(f"the .p2m files mix power and SINR files ({listing})")
    file_kind = kinds.pop()
    if file_kind == "sinr" and len(grids) > 1:
        raise UserError(
            f"{len(grids)} SINR files given; give one SINR file, or one power file per transmitter"
        )
    if file_kind == "power" and len(grids) == 1 and noise is None:
        raise UserError(
            f"{files[0]}: one power file and no noise (noise_dbm=None): the SIR is undefined "
            f"without interferers; give noise_dbm or the other transmitters' files"
        )

    all_x = np.concatenate([g.x_m for g in grids])
    all_y = np.concatenate([g.y_m for g in grids])
    label = str(files[0]) if len(files) == 1 else f"{len(files)} .p2m files"
    if len(grids) > 1:
        _check_same_grid(grids)
    resolution = max(g.resolution_m for g in grids)
    x_axis = _infer_axis(all_x, None, f"{label} (x)", resolution)
    y_axis = _infer_axis(all_y, None, f"{label} (y)", resolution)
    shape = (y_axis.n, x_axis.n)
    present = np.zeros(shape, dtype=bool)  # a receiver row exists there (in any file)

    if file_kind == "sinr":
        g = grids[0]
        sinr, cells = _place(g.x_m, g.y_m, g.values, x_axis, y_axis, str(g.path))
        present[cells[:, 0], cells[:, 1]] = True
        noise = None
    else:
        power_mw = np.zeros((len(grids), *shape))
        for t, g in enumerate(grids):
            p_dbm, cells = _place(g.x_m, g.y_m, g.values, x_axis, y_axis, str(g.path))
            present[cells[:, 0], cells[:, 1]] = True
            power_mw[t] = np.where(np.isfinite(p_dbm), 10.0 ** (np.nan_to_num(p_dbm) / 10.0), 0.0)
        best = power_mw.max(axis=0)
        interference = power_mw.sum(axis=0) - best
        floor_dbm = NO_PATH_LEVEL if noise is None else noise
        with np.errstate(divide="ignore", invalid="ignore"):
            denom = interference + 10.0 ** (floor_dbm / 10.0)
            sinr = np.where(best > 0, 10.0 * np.log10(best / denom), np.nan)
    valid = np.isfinite(sinr)
    gap_fraction = float(1.0 - valid.mean())
    try:
        sinr = fill_gaps_interpolated(sinr, valid)
    except ValueError:
        raise UserError(
            f"{label}: no receiver was reached by any transmitter (every value missing or "
            f"<= {NO_PATH_LEVEL:g}); nothing to build a radio map from"
        ) from None

    dx, dy = x_axis.step, y_axis.step
    if math.isnan(dx) and math.isnan(dy):
        if area is None and cell is None:
            raise UserError(
                f"{label}: a single receiver position gives no grid spacing; "
                f"give area_m or cell_size_m"
            )
        dx = dy = math.nan
    elif math.isnan(dx):
        dx = dy
    elif math.isnan(dy):
        dy = dx
    ny, nx = shape
    if area is not None:
        width, height = area
        if cell is None:
            cw, ch = width / nx, height / ny
            cell = cw if math.isclose(cw, ch, rel_tol=1e-6) else math.sqrt(cw * ch)
        out_shape = (max(1, round(height / cell)), max(1, round(width / cell)))
    elif cell is not None:
        if math.isnan(dx):  # one receiver: one cell of the requested size
            out_shape = (1, 1)
        else:
            out_shape = (max(1, round(ny * dy / cell)), max(1, round(nx * dx / cell)))
    else:
        if not math.isclose(dx, dy, rel_tol=1e-2):
            raise UserError(
                f"{label}: the receiver spacing differs along x ({dx:.6g} m) and y "
                f"({dy:.6g} m) but radio-map cells are square; give cell_size_m or area_m"
            )
        cell = 0.5 * (dx + dy)
        out_shape = shape
    if out_shape[0] * out_shape[1] > MAX_CELLS:
        raise UserError(
            f"{label}: a {cell:g}-m cell makes a {out_shape[1]} x {out_shape[0]} grid, past the "
            f"bound of {MAX_CELLS:,} cells; give a larger cell_size_m"
        )
    sinr = rescale_grid(sinr, out_shape)
    outage = np.clip(sinr_to_outage(sinr, threshold, k_factor), 0.0, 1.0)

    z_all = np.concatenate([g.z_m for g in grids])
    altitude = float(np.median(z_all)) if altitude is None else altitude
    corner_x = x_axis.start - (0.0 if math.isnan(dx) else 0.5 * dx)
    corner_y = y_axis.start - (0.0 if math.isnan(dy) else 0.5 * dy)
    meta: dict[str, Any] = {
        "source": "wireless-insite-p2m",
        "files": [p.name for p in files],
        "kind": file_kind,
        "noise_dbm": noise,
        "gap_fraction": gap_fraction,
        "gaps_filled": {
            "missing_receivers": int((~present).sum()),
            "unreached_receivers": int((present & ~valid).sum()),
            "method": INTERPOLATION,
        },
        "transmitters": len(grids) if file_kind == "power" else None,
        "scene_origin_m": [corner_x, corner_y],
        "receiver_grid_shape": [ny, nx],
        "receiver_spacing_m": [None if math.isnan(dx) else dx, None if math.isnan(dy) else dy],
    }
    return RadioMap(
        sinr_db=sinr,
        outage=outage,
        cell_size_m=cell,
        origin_m=(0.0, 0.0),
        altitude_m=altitude,
        name=name if name is not None else _default_name(files),
        meta=meta,
    )


# ---------------------------------------------------------------------- CLI entry


_NONE_WORDS = {"none", "off", "null", ""}


def _coerce_option(key: str, value: Any) -> Any:
    """Turn CLI-style strings into the types :func:`import_p2m` expects."""
    if value is None or not isinstance(value, str):
        return value
    text = value.strip()
    if key == "area_m":
        parts = [p for p in re.split(r"[x,\s]+", text.lower()) if p]
        if len(parts) != 2:
            raise UserError(
                f"area_m must be 'WIDTHxHEIGHT' in metres (e.g. 960x630), got {value!r}"
            )
        return (_positive(parts[0], "area width"), _positive(parts[1], "area height"))
    if key in ("noise_dbm", "k_factor_db", "altitude_m", "cell_size_m"):
        if text.lower() in _NONE_WORDS:
            return None
        return _finite(text, key)
    if key == "threshold_db":
        return _finite(text, key)
    return value


def import_p2m_command(files: list[str], out: str, **options: Any) -> RadioMap:
    """CLI entry: import ``.p2m`` files with :func:`import_p2m` and save the map to ``out``.

    Args:
        files: the ``.p2m`` files (one power file per transmitter, or one SINR file).
        out: the ``.npz`` file to write (``.npz`` is appended when missing).
        **options: keyword options of :func:`import_p2m` (``kind``, ``noise_dbm``,
            ``threshold_db``, ``k_factor_db``, ``area_m``, ``cell_size_m``, ``altitude_m``,
            ``name``). An option that is None counts as not given (its default applies, as
            an unset command-line flag), so the SIR (no noise) is asked for with
            ``noise_dbm="none"`` (or ``"off"``). Strings are accepted as a command line gives
            them: numbers, ``"none"``, ``"960x630"`` or ``"960,630"`` for an area.

    Returns:
        the map written.

    Raises:
        UserError: no file, no output path, an unknown option, or any import error.
    """
    if isinstance(files, (str, Path)):
        files = [str(files)]
    if not files:
        raise UserError("import-p2m: give at least one .p2m file")
    if not out or not str(out).strip():
        raise UserError("import-p2m: give the output .npz file")
    allowed = set(inspect.signature(import_p2m).parameters) - {"paths"}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise UserError(
            f"import-p2m: unknown option(s) {', '.join(unknown)}; known: "
            f"{', '.join(sorted(allowed))}"
        )
    kwargs = {
        key: _coerce_option(key, value) for key, value in options.items() if value is not None
    }
    out_path = Path(out)
    if out_path.is_dir():
        raise UserError(f"import-p2m: output {out_path} is a directory; give a .npz file name")
    radio_map = import_p2m([Path(f) for f in files], **kwargs)
    radio_map.save(out_path)
    return radio_map
