"""Scenario files: a city nobody here has seen, described in TOML.

Wherever a scenario name is accepted, a path ending in ``.toml`` names a scenario file::

    name = "ottawa"                 # optional; default: the file's stem
    description = "Ottawa centre"   # optional
    radio_map = "ottawa.npz"        # a RadioMap .npz, or a list of Wireless InSite .p2m files
    max_steps = 300                 # S_max

    [launch_area]                   # metres, in the map's coordinates
    x_min_m = 50.0
    x_max_m = 250.0
    y_min_m = 50.0
    y_max_m = 250.0

    [target_area]
    x_min_m = 600.0
    x_max_m = 900.0
    y_min_m = 350.0
    y_max_m = 600.0

    [p2m]                           # optional, .p2m maps only: options of the importer
    noise_dbm = -95.0               # (uavoran.radio.p2m.import_p2m: kind, noise_dbm,
    area_m = [960.0, 630.0]         # threshold_db, k_factor_db, area_m, cell_size_m, ...)

    [map_error]                     # optional: the map above is the one the UAV is given;
    db = 6.0                        # the true map is it plus a correlated SINR error of this
    corr_m = 50.0                   # std [dB] (default 0), decorrelation distance [m]
    seed = 0                        # (default 50) and field (default 0)

``[map_error]`` is the scenario's own error between the map given and the true map
(:mod:`uavoran.radio.map_error`); an env's ``map_error_*`` settings (the commands'
``--map-error-*`` options) take precedence over each of its keys.

Relative map paths are relative to the TOML file's folder. ``.p2m`` files go through
:func:`uavoran.radio.p2m.import_p2m_command`, as ``uavoran radiomap import-p2m`` does; the
imported map is cached in ``<cache dir>/radiomaps`` under a hash of the files and options.

Everything is checked before any work, and each mistake is one :class:`UserError` line
naming the field. Files are parsed once per process (cached by resolved path, and reloaded
when the file changes).

A service receives the same keys as a table instead of a file, with the map itself in
``radio_map`` (:func:`scenario_from_table`), and checks them the same way.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
import tomllib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.env.scenarios import NAME, Area, Scenario, cache_dir, is_library
from uavoran.errors import UserError
from uavoran.radio.map_error import MapError
from uavoran.radio.radiomap import RadioMap

SUFFIX = ".toml"
"""A scenario reference ending in this (any case) is a scenario file."""

KEYS = (
    "name",
    "description",
    "radio_map",
    "max_steps",
    "launch_area",
    "target_area",
    "p2m",
    "map_error",
)
"""The top-level keys a scenario file may hold."""

TABLE_KEYS = ("name", "description", "radio_map", "max_steps", "launch_area", "target_area")
"""The keys of a scenario given as a table (:func:`scenario_from_table`): a file's but
``p2m``, ``name`` required."""

AREA_KEYS = ("x_min_m", "x_max_m", "y_min_m", "y_max_m")
MAP_ERROR_KEYS = ("db", "corr_m", "seed")
"""The keys of a scenario file's ``[map_error]`` table."""


def is_scenario_file(ref: str) -> bool:
    """Whether the scenario reference ``ref`` names a scenario file (ends in ``.toml``)."""
    return str(ref).lower().endswith(SUFFIX)


def load_scenario_file(path: str | os.PathLike[str]) -> Scenario:
    """The :class:`Scenario` a TOML scenario file describes (see the module docstring).

    The scenario's ``scenario_file`` is the file's resolved path, through which
    :meth:`Scenario.radio_map` finds the map again.

    Raises:
        UserError: one line naming the field at fault: a missing or unreadable file, invalid
            TOML, unknown keys, a missing or unreadable map (``radio_map``), an area that is
            not a proper rectangle inside the map's extent or has no free cell
            (``launch_area``, ``target_area``), ``max_steps`` missing or not an int > 0,
            a ``map_error`` that is not a table of ``db`` >= 0, ``corr_m`` > 0 and ``seed``
            >= 0.
    """
    return _load(*_stamp(path))[0]


def scenario_file_map(path: str | os.PathLike[str]) -> RadioMap:
    """The radio map of the scenario file at ``path`` (loaded once per process)."""
    return _load(*_stamp(path))[1]


def scenario_from_table(
    data: Mapping[str, Any], where: str = "scenario"
) -> tuple[Scenario, RadioMap]:
    """The scenario a table of a scenario file's keys (:data:`TABLE_KEYS`) defines, and its
    map: ``radio_map`` holds the map itself, the content of its ``.npz`` file (bytes) or a
    :class:`RadioMap`, not a path; ``name`` is required (there is no file stem). What a
    service receives instead of a file (``POST /v1/scenarios``).

    Raises:
        UserError: one line ``{where}: {field}: {reason}``, the checks of
            :func:`load_scenario_file`: a missing or unreadable map (``radio_map``), an area
            outside the map or without a free cell, ``max_steps`` not an int > 0, a name
            that is not a scenario name or is a built-in one, an unknown key.
    """
    fail = _Fail(where)
    if not isinstance(data, Mapping):
        raise UserError(f"{where}: must be a table of {', '.join(TABLE_KEYS)}")
    _known_keys(data, TABLE_KEYS, where)
    name, description, max_steps, launch, target = _definition(
        data, fail, stem=None, description="registered scenario"
    )
    radio_map = _table_map(data.get("radio_map"), fail)
    _check_map_and_areas(radio_map, launch, target, fail)
    scenario = Scenario(
        name=name,
        description=description,
        launch_area=launch,
        target_area=target,
        max_steps=max_steps,
    )
    return scenario, radio_map


# ---------------------------------------------------------------------------- internals
def _stamp(path: str | os.PathLike[str]) -> tuple[str, int, int]:
    """The cache key of a scenario file: resolved path, modification time and size."""
    file = Path(path).expanduser()
    try:
        resolved = file.resolve()
        st = resolved.stat()
    except OSError:
        raise UserError(f"scenario file {file} not found") from None
    if not resolved.is_file():
        raise UserError(f"scenario file {file} is not a file")
    return str(resolved), st.st_mtime_ns, st.st_size


class _Fail:
    """Raises one-line UserErrors naming the file (or what else was read) and the field."""

    def __init__(self, where: str):
        self.where = where

    def __call__(self, field: str, message: str | Exception) -> UserError:
        text = " ".join(str(message).split())  # one line, whatever the cause printed
        return UserError(f"{self.where}: {field}: {text}")


@lru_cache(maxsize=64)
def _load(resolved: str, _mtime_ns: int, _size: int) -> tuple[Scenario, RadioMap]:
    path = Path(resolved)
    fail = _Fail(f"scenario file {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UserError(f"scenario file {path}: cannot read it: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        text = " ".join(str(exc).split())
        raise UserError(f"scenario file {path}: not valid TOML: {text}") from None

    # every check that needs no map first
    _known_keys(data, KEYS, f"scenario file {path}")
    name, description, max_steps, launch, target = _definition(
        data, fail, stem=path.stem, description=f"scenario file {path.name}"
    )
    files, options = _map_ref(data, path.parent, fail)
    map_error = _map_error(data, fail)

    # then the map, and the areas against it
    radio_map = _read_map(files, options, fail)
    _check_map_and_areas(radio_map, launch, target, fail)
    scenario = Scenario(
        name=name,
        description=description,
        launch_area=launch,
        target_area=target,
        max_steps=max_steps,
        scenario_file=resolved,
        map_error=map_error,
    )
    return scenario, radio_map


def _known_keys(data: Mapping[str, Any], known: tuple[str, ...], where: str) -> None:
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise UserError(
            f"{where}: unknown key{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(map(str, unknown))}; known keys: {', '.join(known)}"
        )


def _definition(
    data: Mapping[str, Any], fail: _Fail, *, stem: str | None, description: str
) -> tuple[str, str, int, Area, Area]:
    """Name, description, S_max and the two areas: every check that needs no map."""
    name = _name(data, stem, fail)
    description = data.get("description", description)
    if not isinstance(description, str):
        raise fail("description", f"must be a string, got {description!r}")
    max_steps = data.get("max_steps")
    if max_steps is None:
        raise fail("max_steps", "missing; give S_max, the step budget of an episode (an int > 0)")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps <= 0:
        raise fail("max_steps", f"must be an int > 0, got {max_steps!r}")
    return (
        name,
        description,
        max_steps,
        _area(data, "launch_area", fail),
        _area(data, "target_area", fail),
    )


def _name(data: Mapping[str, Any], stem: str | None, fail: _Fail) -> str:
    rule = "1-64 letters, digits, '_', '.' or '-', starting with a letter or digit"
    if "name" in data:
        name = data["name"]
        if not isinstance(name, str) or not NAME.fullmatch(name) or is_scenario_file(name):
            raise fail("name", f"{name!r} is not a scenario name: {rule}")
        origin = ""
    elif stem is None:
        raise fail("name", f"missing; give the scenario a name: {rule}")
    else:
        name = re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip("-._")[:64] or "scenario"
        origin = " (the file's stem)"
    if is_library(name):
        raise fail("name", f"{name!r}{origin} is a built-in scenario; give the city its own name")
    return name


def _number(value: Any, field: str, fail: _Fail) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(field, f"must be a finite number of metres, got {value!r}")
    return float(value)


def _area(data: Mapping[str, Any], key: str, fail: _Fail) -> Area:
    table = data.get(key)
    want = f"a table [{key}] with {', '.join(AREA_KEYS)} in metres"
    if table is None:
        raise fail(key, f"missing; give {want}")
    if not isinstance(table, dict):
        raise fail(key, f"must be {want}, got {table!r}")
    unknown = sorted(set(table) - set(AREA_KEYS))
    if unknown:
        raise fail(key, f"unknown key(s) {', '.join(unknown)}; known: {', '.join(AREA_KEYS)}")
    missing = [k for k in AREA_KEYS if k not in table]
    if missing:
        raise fail(key, f"missing {', '.join(missing)}")
    x0, x1, y0, y1 = (_number(table[k], f"{key}.{k}", fail) for k in AREA_KEYS)
    if not (x0 < x1 and y0 < y1):
        raise fail(
            key,
            f"not a proper rectangle: x [{x0:g}, {x1:g}] m, y [{y0:g}, {y1:g}] m "
            "(x_min_m < x_max_m and y_min_m < y_max_m needed)",
        )
    return Area(x0, x1, y0, y1)


def _map_error(data: Mapping[str, Any], fail: _Fail) -> MapError | None:
    """The ``[map_error]`` table: ``db`` (>= 0 [dB]), ``corr_m`` (> 0 [m]), ``seed`` (an
    int >= 0), each optional; None without the table."""
    table = data.get("map_error")
    if table is None:
        return None
    want = f"a table [map_error] with {', '.join(MAP_ERROR_KEYS)}"
    if not isinstance(table, dict):
        raise fail("map_error", f"must be {want}, got {table!r}")
    unknown = sorted(set(table) - set(MAP_ERROR_KEYS))
    if unknown:
        raise fail(
            "map_error",
            f"unknown key(s) {', '.join(unknown)}; known: {', '.join(MAP_ERROR_KEYS)}",
        )
    try:
        return MapError(**table)
    except UserError as exc:  # "map_error_db must be ...": the field, as the file spells it
        raise fail("map_error", str(exc).replace("map_error_", "", 1)) from None


def _map_ref(
    data: Mapping[str, Any], folder: Path, fail: _Fail
) -> tuple[list[Path], dict[str, Any] | None]:
    """The map's files (one .npz, or .p2m files) and the .p2m import options."""
    ref = data.get("radio_map")
    if ref is None:
        raise fail("radio_map", "missing; give a .npz radio map or a list of .p2m files")
    refs = [ref] if isinstance(ref, str) else ref
    if not isinstance(refs, list) or not refs or not all(isinstance(r, str) and r for r in refs):
        raise fail("radio_map", f"must be a .npz path or a list of .p2m paths, got {ref!r}")
    files = [folder / Path(r).expanduser() for r in refs]  # an absolute path stays absolute
    suffixes = [f.suffix.lower() for f in files]
    p2m = all(s == ".p2m" for s in suffixes)
    if not (p2m or suffixes == [".npz"]):
        raise fail("radio_map", f"must be one .npz file or .p2m files, got {ref!r}")
    for f in files:
        if not f.is_file():
            raise fail("radio_map", f"file not found: {f}")
    options = data.get("p2m")
    if options is not None and not p2m:
        raise fail("p2m", "import options apply to .p2m radio maps only")
    if options is not None and not isinstance(options, dict):
        raise fail("p2m", f"must be a table of import options, got {options!r}")
    return files, (options or {}) if p2m else None


def _read_map(files: list[Path], options: dict[str, Any] | None, fail: _Fail) -> RadioMap:
    try:
        if options is None:
            return RadioMap.load(files[0])
        return _import_p2m(files, options)
    except UserError as exc:
        field = "p2m" if options is not None and str(exc).startswith("import-p2m:") else "radio_map"
        raise fail(field, exc) from None
    except OSError as exc:
        raise fail("radio_map", f"cannot read {exc.filename or files[0]}: {exc.strerror}") from None


def _table_map(value: Any, fail: _Fail) -> RadioMap:
    """The map of a table's ``radio_map``: a :class:`RadioMap`, or a ``.npz`` file's content."""
    if value is None:
        raise fail("radio_map", "missing; give the radio map, the content of its .npz file")
    if isinstance(value, RadioMap):
        return value
    if not isinstance(value, bytes | bytearray | memoryview):
        raise fail("radio_map", f"must be the content of a .npz radio map, got {value!r:.40}")
    try:
        return RadioMap.from_npz_bytes(bytes(value), "the map")
    except UserError as exc:
        raise fail("radio_map", exc) from None


def _check_map(radio_map: RadioMap, fail: _Fail) -> None:
    """What the map's users read from its metadata: a JSON object, O-RU sites as
    ``[x_m, y_m, height_m]`` (pictures draw them)."""
    if not isinstance(radio_map.meta, dict):
        raise fail("radio_map", f"its meta must be a JSON object, got {radio_map.meta!r:.40}")
    sites = radio_map.meta.get("sites_m", [])
    try:
        ok = isinstance(sites, list) and np.isfinite(np.asarray(sites, dtype=float)).all()
        ok = ok and np.asarray(sites, dtype=float).reshape(-1, 3).shape[0] == len(sites)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise fail(
            "radio_map", f"its meta sites_m must be [[x_m, y_m, height_m], ...], got {sites!r:.60}"
        )


def _import_p2m(files: list[Path], options: dict[str, Any]) -> RadioMap:
    """The map of Wireless InSite files, imported as ``radiomap import-p2m`` does (cached)."""
    from uavoran.radio.p2m import import_p2m_command

    digest = hashlib.sha256(json.dumps(options, sort_keys=True, default=str).encode())
    for f in files:
        digest.update(f.name.encode())
        digest.update(hashlib.sha256(f.read_bytes()).digest())
    cached = cache_dir() / "radiomaps" / f"p2m-{digest.hexdigest()[:16]}.npz"
    if cached.is_file():
        try:
            return RadioMap.load(cached)
        except UserError:
            cached.unlink(missing_ok=True)
    names = [str(f) for f in files]
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_name(f"{cached.stem}.{os.getpid()}.tmp.npz")
        radio_map = import_p2m_command(names, str(tmp), **options)
        tmp.replace(cached)
        return radio_map
    except OSError:  # a read-only cache: import into a scratch folder instead
        with tempfile.TemporaryDirectory() as scratch:
            return import_p2m_command(names, str(Path(scratch) / "map.npz"), **options)


def _check_map_and_areas(radio_map: RadioMap, launch: Area, target: Area, fail: _Fail) -> None:
    """The checks a scenario's map and its two areas pass, from a file or a registration."""
    _check_map(radio_map, fail)
    _check_area(radio_map, launch, "launch_area", fail)
    _check_area(radio_map, target, "target_area", fail)


def _check_area(radio_map: RadioMap, area: Area, key: str, fail: _Fail) -> None:
    x0, x1, y0, y1 = radio_map.extent_m
    eps = 1e-6 * radio_map.cell_size_m
    rect = f"[{area.x_min_m:g}, {area.x_max_m:g}] x [{area.y_min_m:g}, {area.y_max_m:g}] m"
    if (
        area.x_min_m < x0 - eps
        or area.x_max_m > x1 + eps
        or area.y_min_m < y0 - eps
        or area.y_max_m > y1 + eps
    ):
        raise fail(
            key, f"{rect} is not inside the map's extent [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m"
        )
    xs, ys = radio_map.cell_centers_m()
    gx, gy = np.meshgrid(xs, ys)
    inside = area.contains(np.stack([gx, gy], axis=-1))
    if not inside.any():
        raise fail(
            key, f"{rect} holds no cell centre (the map's cells are {radio_map.cell_size_m:g} m)"
        )
    if not (inside & ~radio_map.nofly).any():
        raise fail(
            key,
            f"{rect} has no free cell: every cell in it is no-fly (roof at or above the "
            f"{radio_map.altitude_m:g} m flight altitude)",
        )
