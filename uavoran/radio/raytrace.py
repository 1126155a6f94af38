"""Ray-traced radio maps of real cities with Sionna RT (the optional ``[raytracing]`` extra).

The paper ray-traced Ottawa and Rosslyn with Wireless InSite (commercial). Here the same
pipeline runs on Sionna RT's OpenStreetMap city scenes (``munich``, ``etoile``, ``florence``,
``san_francisco``):

1. a crop of the scene (:attr:`SceneConfig.area_m`, scene metres) is gridded into square
   cells; a horizontal measurement plane at the UAV altitude is ray-traced by
   :class:`sionna.rt.RadioMapSolver` for each O-RU sector in turn (shoot-and-bounce, LoS,
   specular reflection and refraction up to ``max_depth`` bounces), giving the path gain of
   every sector in every cell;
2. the UAV attaches to the strongest sector; ``SINR = S / (sum of the other sectors + N)``
   with thermal noise ``N = k T B F`` (defaults: T = 290 K, B = 10 MHz, F = 9 dB, i.e.
   -95.0 dBm; :class:`SceneConfig` holds them);
3. cells that no ray reached (inside tall buildings, deep shadow) are gaps, filled with the
   median SINR (:func:`~uavoran.radio.conversion.fill_gaps_median`);
4. SINR -> outage probability (:func:`~uavoran.radio.conversion.sinr_to_outage`) with
   Rician fading, K = 15 dB, in cells that see their serving sector in line of sight (tested
   geometrically with a ray from the cell to the site) and Rayleigh fading elsewhere, as in
   the simulated-city model.

Frames: the returned :class:`~uavoran.radio.radiomap.RadioMap` is in a *map frame* whose
origin ``(0, 0)`` is the lower-left corner ``(x_min, y_min)`` of the crop, axes parallel to the
scene's (x east, y north, metres); ``meta["scene_origin_m"]`` is that corner in scene
coordinates, so ``scene_xy = map_xy + scene_origin_m``. Heights (altitude, site z, building
heights) stay in scene z, i.e. above the scene's ground datum z = 0. On ``san_francisco``,
whose ground is a terrain mesh (hills up to ~100 m), the height map therefore includes the
terrain: it is the height of whatever the UAV would hit flying at that z.

Everything that needs Sionna (and Dr.Jit / Mitsuba) is imported inside the functions, so this
module, :data:`SHIPPED_DIR` and :func:`load_shipped` (the precomputed maps shipped in
``uavoran/radio/data``) work without the extra.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.errors import UserError
from uavoran.paths import child
from uavoran.radio.conversion import fill_gaps_median, sinr_to_outage
from uavoran.radio.radiomap import RadioMap

SHIPPED_DIR = Path(__file__).parent / "data"
"""Folder of the precomputed ray-traced maps, ``{name}.npz`` (package data)."""

SHIPPED_SAMPLES_PER_TX = 2 * 10**7
"""Rays per sector the shipped maps were traced with (5 m cells, ``max_depth=3``, seed 0):
``raytrace_command(name, None, 5.0, None, SHIPPED_SAMPLES_PER_TX, 3)`` rebuilds one
(1-3.5 min per scene on a 2-core CPU)."""

LIBLLVM_PATH = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
"""Where Debian/Ubuntu's ``libllvm19`` puts the library Dr.Jit's CPU (LLVM) backend needs."""

MITSUBA_VARIANT = "llvm_ad_mono_polarized"
"""Mitsuba variant used for ray tracing (CPU; Sionna RT needs a ``*_ad_mono_polarized`` one)."""

INSTALL_HINT = (
    "ray tracing needs the optional Sionna RT extra: pip install 'uav-oran[raytracing]'; "
    "on CPU, Dr.Jit also needs libLLVM >= 16 (Debian/Ubuntu: apt-get install libllvm19, then "
    f"export DRJIT_LIBLLVM_PATH={LIBLLVM_PATH}). The shipped maps (load_shipped) need none of it."
)

BOLTZMANN = 1.380649e-23  # J/K


class RaytracingUnavailableError(UserError, ImportError):
    """Sionna RT (or the LLVM library Dr.Jit needs on CPU) is not installed."""


@dataclass(frozen=True)
class SceneConfig:
    """One ray-traced city: which Sionna scene, which crop of it, and the O-RU deployment.

    Attributes:
        scene: name of the scene in ``sionna.rt.scene`` (e.g. ``"munich"``).
        area_m: crop ``(x_min, x_max, y_min, y_max)`` in scene metres.
        altitude_m: default UAV altitude (scene z) [m].
        sites_m: ground O-RU sites ``(x, y, z)`` in scene metres.
        boresights_deg: sector boresight azimuths [deg, counter-clockwise from +x]; every
            site has one sector (one transmitter) per entry.
        frequency_hz: carrier frequency [Hz].
        tx_power_dbm: transmit power of each sector [dBm].
        tilt_deg: electrical downtilt of the vertical array below the horizon [deg]
            (a phase taper over the elements; the panel itself is vertical).
        num_rows: elements of the 1 (H) x ``num_rows`` (V) array, half-wavelength spacing,
            3GPP TR 38.901 element pattern, vertical polarisation.
        bandwidth_hz: noise bandwidth [Hz].
        noise_figure_db: receiver noise figure of the UAV [dB].
        temperature_k: noise temperature [K].
        k_factor_db: Rician K factor of cells in line of sight of their serving sector
            (Rayleigh elsewhere); ``None``: Rayleigh everywhere.
        note: a line on how the deployment was chosen.
    """

    scene: str
    area_m: tuple[float, float, float, float]
    altitude_m: float
    sites_m: tuple[tuple[float, float, float], ...]
    boresights_deg: tuple[float, ...] = (0.0, 120.0, 240.0)
    frequency_hz: float = 2.0e9
    tx_power_dbm: float = 20.0
    tilt_deg: float = 10.0
    num_rows: int = 8
    bandwidth_hz: float = 10.0e6
    noise_figure_db: float = 9.0
    temperature_k: float = 290.0
    k_factor_db: float | None = 15.0
    note: str = ""

    @property
    def noise_dbm(self) -> float:
        """Thermal noise power ``10 log10(k T B / 1 mW) + F`` [dBm]."""
        return 10.0 * math.log10(BOLTZMANN * self.temperature_k * self.bandwidth_hz * 1e3) + (
            self.noise_figure_db
        )

    @property
    def sectors(self) -> list[tuple[int, float]]:
        """``(site index, boresight [deg])`` of every transmitter, site-major."""
        return [(s, az) for s in range(len(self.sites_m)) for az in self.boresights_deg]


SCENES: dict[str, SceneConfig] = {
    "munich": SceneConfig(
        scene="munich",
        area_m=(-600.0, 400.0, -400.0, 300.0),
        altitude_m=100.0,
        sites_m=(
            (-408.0, -202.0, 24.5),
            (98.0, -182.0, 35.2),
            (-148.0, 178.0, 27.3),
            (292.0, 228.0, 24.3),
        ),
        note=(
            "old town (Marienplatz), 1000 x 700 m; roofs mostly 15-25 m, Frauenkirche towers "
            "98 m; 4 rooftop sites (roof + 5 m) on a ~450 m grid"
        ),
    ),
    "etoile": SceneConfig(
        scene="etoile",
        area_m=(-420.0, 420.0, -330.0, 330.0),
        altitude_m=80.0,
        sites_m=((-248.0, -138.0, 29.6), (178.0, -208.0, 26.7), (18.0, 222.0, 28.9)),
        note=(
            "the whole Place de l'Etoile scene, 840 x 660 m; Haussmann blocks 20-25 m, Arc de"
            " Triomphe 50 m; 3 rooftop sites (roof + 5 m) around the square"
        ),
    ),
    "florence": SceneConfig(
        scene="florence",
        area_m=(-450.0, 450.0, -450.0, 450.0),
        altitude_m=100.0,
        sites_m=(
            (-242.0, -268.0, 26.1),
            (202.0, -258.0, 25.5),
            (-262.0, 212.0, 22.7),
            (218.0, 222.0, 25.3),
        ),
        note=(
            "historic centre, 900 x 900 m; roofs 15-20 m, Duomo 114 m (the only no-fly "
            "cells); 4 rooftop sites (roof + 5 m) on a ~450 m square"
        ),
    ),
    "san_francisco": SceneConfig(
        scene="san_francisco",
        area_m=(-400.0, 600.0, -400.0, 400.0),
        altitude_m=90.0,
        sites_m=(
            (-218.0, -192.0, 78.8),
            (352.0, -198.0, 51.6),
            (-142.0, 192.0, 25.3),
            (372.0, 228.0, 62.4),
        ),
        note=(
            "central 1000 x 800 m of the scene, on its terrain mesh (hills to ~100 m, high-"
            "rises to 171 m); 4 rooftop sites (roof + 5 m)"
        ),
    ),
}


def scene_config(name: str) -> SceneConfig:
    """The :class:`SceneConfig` called ``name``; a :class:`UserError` naming the known ones."""
    try:
        return SCENES[name]
    except KeyError:
        raise UserError(
            f"unknown ray-traced scene {name!r}; known: {', '.join(sorted(SCENES))}"
        ) from None


# ---------------------------------------------------------------------- shipped maps
def shipped_names() -> list[str]:
    """Names of the ray-traced maps shipped with the package."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.npz"))


def load_shipped(name: str) -> RadioMap:
    """Load the precomputed map ``uavoran/radio/data/{name}.npz`` (needs no Sionna)."""
    path = child(SHIPPED_DIR, name, ".npz")
    if not path.is_file():
        known = ", ".join(shipped_names()) or "none"
        raise UserError(f"no shipped ray-traced map {name!r} (shipped: {known})")
    return RadioMap.load(path)


# ---------------------------------------------------------------------- sionna plumbing
@functools.cache
def _llvm_backend_problem(variant: str, libllvm: str) -> str | None:
    """Why Dr.Jit's LLVM backend cannot start here, found in a child process (None: it
    can). Dr.Jit aborts the whole process on a libLLVM older than it needs (14 and 15, which
    Chromium's mesa brings, load and then abort), so it is tried where an abort costs
    nothing. ``libllvm``: the DRJIT_LIBLLVM_PATH the child gets ("" for none)."""
    code = (
        f"import drjit as dr, mitsuba; mitsuba.set_variant({variant!r})\n"
        "from drjit.llvm import Float\n"
        "a = dr.arange(Float, 8); dr.eval(a)\n"
        "version = '.'.join(map(str, dr.detail.llvm_version()))\n"
        "if dr.detail.llvm_version()[0] < 16:\n"
        "    raise SystemExit(f'Dr.Jit loaded libLLVM {version}: it needs libLLVM >= 16')\n"
        "dr.eval(dr.minimum(a, 1.0 - a))  # (what LLVM 14 and 15 abort on)\n"
    )
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": libllvm} if libllvm else dict(os.environ)
    try:
        child = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
        )
    except subprocess.TimeoutExpired:
        return "Dr.Jit did not start within 300 s"
    if child.returncode == 0:
        return None
    which = libllvm or "the one it finds first"
    if child.returncode < 0:
        name = signal.Signals(-child.returncode).name
        return f"Dr.Jit was killed by {name} loading libLLVM ({which}): it needs libLLVM >= 16"
    lines = child.stderr.strip().splitlines()
    return f"{lines[-1]} ({which})" if lines else f"Dr.Jit exited with status {child.returncode}"


def _import_sionna(variant: str = MITSUBA_VARIANT) -> tuple[Any, Any, Any]:
    """Import ``(mitsuba, drjit, sionna.rt)`` with a CPU variant set, or raise a clear error
    (a libLLVM Dr.Jit would abort on is found in a child process first)."""
    if os.path.isfile(LIBLLVM_PATH):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", LIBLLVM_PATH)
    if "drjit" not in sys.modules:  # (once loaded, Dr.Jit's backend is the one it has)
        problem = _llvm_backend_problem(variant, os.environ.get("DRJIT_LIBLLVM_PATH", ""))
        if problem is not None:
            raise RaytracingUnavailableError(f"{INSTALL_HINT} (cause: {problem})")
    try:
        import drjit as dr
        import mitsuba as mi

        if mi.variant() is None or not str(mi.variant()).endswith("_ad_mono_polarized"):
            mi.set_variant(variant)
        import sionna.rt as rt
    except Exception as exc:  # ImportError, or Dr.Jit failing to load libLLVM
        raise RaytracingUnavailableError(f"{INSTALL_HINT} (cause: {exc})") from exc
    return mi, dr, rt


def sionna_rt_version() -> str | None:
    """Installed Sionna RT version, or ``None`` (does not import Sionna)."""
    from importlib import metadata

    try:
        return metadata.version("sionna-rt")
    except metadata.PackageNotFoundError:
        return None


def load_scene(name: str) -> Any:
    """Load Sionna's built-in scene ``name`` (``sionna.rt.scene.<name>``) as a ``Scene``."""
    _, _, rt = _import_sionna()
    path = getattr(rt.scene, name, None)
    if not isinstance(path, str):
        raise UserError(f"sionna.rt.scene has no scene {name!r}")
    return rt.load_scene(path, merge_shapes=True)


def _grid(
    area: tuple[float, float, float, float], cell_size_m: float
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """``(nx, ny, xs, ys)``: cell counts and cell-centre coordinates of the crop (scene m).

    The grid starts at ``(x_min, y_min)`` and has ``round(width / cell)`` cells per side.
    """
    x_min, x_max, y_min, y_max = (float(v) for v in area)
    if cell_size_m <= 0 or x_max <= x_min or y_max <= y_min:
        raise UserError(f"bad area {area} or cell size {cell_size_m}")
    nx = max(1, round((x_max - x_min) / cell_size_m))
    ny = max(1, round((y_max - y_min) / cell_size_m))
    xs = x_min + (np.arange(nx) + 0.5) * cell_size_m
    ys = y_min + (np.arange(ny) + 0.5) * cell_size_m
    return nx, ny, xs, ys


def building_height_map(
    scene: Any,
    area: tuple[float, float, float, float],
    cell_size_m: float,
    supersample: int = 1,
) -> np.ndarray:
    """Roof height per cell ``(ny, nx)`` [m, scene z] from rays cast straight down.

    ``scene`` is a Sionna ``Scene`` (or a bare ``mitsuba.Scene``). Each cell casts
    ``supersample**2`` rays from above the scene's bounding box and keeps the highest hit,
    so that a thin tower is not missed on a coarse grid. A ray that hits nothing, or the
    flat ground at z = 0, gives 0; on a terrain mesh it gives the terrain height.
    """
    mi, dr, _ = _import_sionna()
    mi_scene = getattr(scene, "mi_scene", scene)
    nx, ny, xs, ys = _grid(area, cell_size_m)
    n = max(1, int(supersample))
    offsets = ((np.arange(n) + 0.5) / n - 0.5) * cell_size_m
    sx = (xs[None, :, None, None] + offsets[None, None, None, :]).repeat(ny, 0).repeat(n, 2)
    sy = (ys[:, None, None, None] + offsets[None, None, :, None]).repeat(nx, 1).repeat(n, 3)
    top = float(mi_scene.bbox().max[2]) + 10.0
    count = sx.size
    origin = mi.Point3f(
        mi.Float(sx.ravel().astype(np.float32)),
        mi.Float(sy.ravel().astype(np.float32)),
        mi.Float(np.full(count, top, dtype=np.float32)),
    )
    ray = mi.Ray3f(origin, mi.Vector3f(0.0, 0.0, -1.0))
    si = mi_scene.ray_intersect(ray)
    valid = np.asarray(si.is_valid(), dtype=bool)
    z = np.where(valid, np.asarray(si.p.z, dtype=np.float64), 0.0)
    z = np.maximum(z, 0.0).reshape(ny, nx, n, n)
    dr.eval()
    return z.max(axis=(2, 3)).astype(np.float32)


def _tilt_precoder(mi: Any, scene: Any, tilt_deg: float) -> tuple[Any, Any]:
    """Unit-norm phase taper steering the vertical array ``tilt_deg`` below the horizon.

    Sionna's synthetic array multiplies element ``k`` by ``exp(j 2 pi r.d_k / lambda)``
    (``d_k`` the element position) and then by the precoder, unconjugated; the precoder
    ``exp(-j 2 pi r0.d_k / lambda)`` with ``r0`` pointing ``tilt_deg`` below the horizon
    therefore puts the beam there (``r0.d_k = -z_k sin(tilt)``).
    """
    z = np.asarray(scene.tx_array.normalized_positions.z, dtype=np.float64)  # [wavelengths]
    phase = 2.0 * np.pi * z * math.sin(math.radians(tilt_deg))
    norm = 1.0 / math.sqrt(z.size)
    return (
        mi.Float((np.cos(phase) * norm).astype(np.float32)),
        mi.Float((np.sin(phase) * norm).astype(np.float32)),
    )


def _los_mask(mi: Any, mi_scene: Any, cells: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Whether the segment from each cell point ``(n, 3)`` to its target ``(n, 3)`` is clear."""
    d = targets - cells
    dist = np.linalg.norm(d, axis=1)
    d = d / np.maximum(dist, 1e-9)[:, None]
    to_f = lambda a: mi.Float(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
    ray = mi.Ray3f(
        mi.Point3f(to_f(cells[:, 0]), to_f(cells[:, 1]), to_f(cells[:, 2])),
        mi.Vector3f(to_f(d[:, 0]), to_f(d[:, 1]), to_f(d[:, 2])),
    )
    ray.maxt = to_f(np.maximum(dist - 0.5, 0.0))
    blocked = np.asarray(mi_scene.ray_test(ray), dtype=bool)
    return ~blocked


def _prepare_scene(cfg: SceneConfig) -> tuple[Any, Any, Any, Any, tuple[Any, Any]]:
    """Load ``cfg``'s scene with its frequency and arrays: ``(mi, dr, rt, scene, precoder)``."""
    mi, dr, rt = _import_sionna()
    scene = load_scene(cfg.scene)
    scene.frequency = float(cfg.frequency_hz)
    scene.bandwidth = float(cfg.bandwidth_hz)
    scene.temperature = float(cfg.temperature_k)
    scene.tx_array = rt.PlanarArray(
        num_rows=cfg.num_rows,
        num_cols=1,
        vertical_spacing=0.5,
        horizontal_spacing=0.5,
        pattern="tr38901",
        polarization="V",
    )
    scene.rx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    return mi, dr, rt, scene, _tilt_precoder(mi, scene, cfg.tilt_deg)


def _trace_gains(
    cfg: SceneConfig,
    prepared: tuple[Any, Any, Any, Any, tuple[Any, Any]],
    *,
    cell_size_m: float,
    altitude_m: float,
    samples_per_tx: int,
    max_depth: int,
    seed: int,
    progress: bool,
    label: str,
) -> np.ndarray:
    """Path gain ``(num_sectors, ny, nx)`` [linear] of every sector, one solver run each."""
    from tqdm.auto import tqdm

    mi, _, rt, scene, precoder = prepared
    nx, ny, _, _ = _grid(cfg.area_m, cell_size_m)
    x_min, y_min = float(cfg.area_m[0]), float(cfg.area_m[2])
    width, height = nx * cell_size_m, ny * cell_size_m
    center = mi.Point3f(x_min + width / 2.0, y_min + height / 2.0, float(altitude_m))
    sectors = cfg.sectors
    gains = np.zeros((len(sectors), ny, nx), dtype=np.float64)
    solver = rt.RadioMapSolver()
    per_site = len(cfg.boresights_deg)
    with tqdm(sectors, desc=f"ray tracing {label}", unit="sector", disable=not progress) as bar:
        for k, (site, azimuth) in enumerate(bar):
            x, y, z = (float(v) for v in cfg.sites_m[site])
            tx = rt.Transmitter(
                name=f"oru{site}_s{k % per_site}",
                position=mi.Point3f(x, y, z),
                orientation=mi.Point3f(math.radians(azimuth), 0.0, 0.0),
                power_dbm=float(cfg.tx_power_dbm),
            )
            scene.add(tx)
            try:
                rm = solver(
                    scene,
                    center=center,
                    orientation=mi.Point3f(0.0, 0.0, 0.0),
                    size=mi.Point2f(width, height),
                    cell_size=mi.Point2f(cell_size_m, cell_size_m),
                    precoding_vec=precoder,
                    samples_per_tx=int(samples_per_tx),
                    max_depth=int(max_depth),
                    seed=int(seed),
                )
                pg = np.asarray(rm.path_gain.numpy(), dtype=np.float64)
            finally:
                scene.remove(tx.name)
            if pg.shape != (1, ny, nx):
                raise RuntimeError(
                    f"Sionna returned a {pg.shape} radio map, expected (1, {ny}, {nx})"
                )
            gains[k] = pg[0]
    return gains


def trace_path_gains(
    name: str,
    *,
    cell_size_m: float = 5.0,
    altitude_m: float | None = None,
    samples_per_tx: int = 10**6,
    max_depth: int = 3,
    seed: int = 0,
    progress: bool = True,
) -> np.ndarray:
    """Path gain ``(num_sectors, ny, nx)`` [linear, 0 = no path] of every sector of scene
    ``name`` (in :attr:`SceneConfig.sectors` order) on the grid of :func:`raytrace_radiomap`.

    Includes the transmit array gain (electrical tilt), excludes the transmit power.
    """
    cfg = scene_config(name)
    alt = float(cfg.altitude_m if altitude_m is None else altitude_m)
    return _trace_gains(
        cfg,
        _prepare_scene(cfg),
        cell_size_m=cell_size_m,
        altitude_m=alt,
        samples_per_tx=samples_per_tx,
        max_depth=max_depth,
        seed=seed,
        progress=progress,
        label=name,
    )


def raytrace_radiomap(
    name: str,
    *,
    cell_size_m: float = 5.0,
    altitude_m: float | None = None,
    samples_per_tx: int = 10**6,
    max_depth: int = 3,
    threshold_db: float = 0.0,
    seed: int = 0,
    progress: bool = True,
) -> RadioMap:
    """Ray-trace the SINR / outage map of scene ``name`` (a key of :data:`SCENES`).

    Args:
        name: scene configuration, e.g. ``"munich"``.
        cell_size_m: side of the grid cells [m].
        altitude_m: UAV altitude (scene z) [m]; default: the configuration's.
        samples_per_tx: rays shot per sector (Fibonacci lattice over the sphere).
        max_depth: maximum number of bounces (reflections / refractions).
        threshold_db: SINR threshold of an outage [dB].
        seed: seed of the solver's sampler.
        progress: show a progress bar over the sectors.

    Returns:
        the map in the map frame (origin at the crop's lower-left corner, see the module
        docstring), with the roof height of each cell in ``building_height_m``.
    """
    cfg = scene_config(name)
    alt = float(cfg.altitude_m if altitude_m is None else altitude_m)
    t0 = time.perf_counter()
    prepared = _prepare_scene(cfg)
    mi, dr, rt, scene, _ = prepared
    nx, ny, xs, ys = _grid(cfg.area_m, cell_size_m)
    x_min, y_min = float(cfg.area_m[0]), float(cfg.area_m[2])
    width, height = nx * cell_size_m, ny * cell_size_m
    sectors = cfg.sectors
    gains = _trace_gains(
        cfg,
        prepared,
        cell_size_m=cell_size_m,
        altitude_m=alt,
        samples_per_tx=samples_per_tx,
        max_depth=max_depth,
        seed=seed,
        progress=progress,
        label=name,
    )
    trace_s = time.perf_counter() - t0

    # SINR of the best sector against the sum of the others plus thermal noise.
    power_mw = 10.0 ** (cfg.tx_power_dbm / 10.0)
    noise_mw = 10.0 ** (cfg.noise_dbm / 10.0)
    rss = gains * power_mw
    best = np.argmax(rss, axis=0)
    signal = np.take_along_axis(rss, best[None], axis=0)[0]
    interference = np.maximum(rss.sum(axis=0) - signal, 0.0)
    gap = ~(gains > 0).any(axis=0)
    with np.errstate(divide="ignore"):
        sinr_raw = 10.0 * np.log10(signal / (interference + noise_mw))
    sinr_db = fill_gaps_median(sinr_raw, valid=~gap)

    # Line of sight to the serving site (nearest site where no ray arrived) -> fading model.
    sites = np.asarray(cfg.sites_m, dtype=np.float64)
    site_of_sector = np.asarray([s for s, _ in sectors])
    gx, gy = np.meshgrid(xs, ys)
    cells = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, alt)], axis=1)
    nearest = np.argmin(
        ((cells[:, None, :2] - sites[None, :, :2]) ** 2).sum(axis=2), axis=1
    ).reshape(ny, nx)
    serving_site = np.where(gap, nearest, site_of_sector[best])
    los = _los_mask(mi, scene.mi_scene, cells, sites[serving_site.ravel()]).reshape(ny, nx)
    if cfg.k_factor_db is None:
        outage = sinr_to_outage(sinr_db, threshold_db)
    else:
        outage = np.where(
            los,
            sinr_to_outage(sinr_db, threshold_db, cfg.k_factor_db),
            sinr_to_outage(sinr_db, threshold_db),
        )
    outage = np.clip(outage, 0.0, 1.0)

    heights = building_height_map(scene, cfg.area_m, cell_size_m)
    dr.eval()
    meta: dict[str, Any] = {
        "source": "sionna-rt",
        "scene": cfg.scene,
        "scene_origin_m": [x_min, y_min],
        "area_scene_m": [x_min, x_min + width, y_min, y_min + height],
        "frame": "map origin (0, 0) = scene (x_min, y_min); z = scene z",
        "sites_m": [[x - x_min, y - y_min, z] for x, y, z in cfg.sites_m],
        "boresights_deg": list(cfg.boresights_deg),
        "num_sectors": len(sectors),
        "frequency_hz": cfg.frequency_hz,
        "tx_power_dbm": cfg.tx_power_dbm,
        "tilt_deg": cfg.tilt_deg,
        "array": f"1x{cfg.num_rows} vertical, lambda/2, tr38901, V-pol, electrical tilt",
        "rx_antenna": "iso, V-pol",
        "bandwidth_hz": cfg.bandwidth_hz,
        "noise_figure_db": cfg.noise_figure_db,
        "noise_dbm": cfg.noise_dbm,
        "threshold_db": threshold_db,
        "fading": (
            "rayleigh"
            if cfg.k_factor_db is None
            else f"rician K={cfg.k_factor_db:g} dB on LoS to serving site, rayleigh otherwise"
        ),
        "k_factor_db": cfg.k_factor_db,
        "samples_per_tx": int(samples_per_tx),
        "max_depth": int(max_depth),
        "seed": int(seed),
        "sionna_rt_version": getattr(rt, "__version__", None) or sionna_rt_version(),
        "gap_fraction": float(gap.mean()),
        "los_fraction": float(los.mean()),
        "trace_time_s": round(trace_s, 2),
        "wall_time_s": round(time.perf_counter() - t0, 2),
    }
    return RadioMap(
        sinr_db=sinr_db,
        outage=outage,
        cell_size_m=cell_size_m,
        origin_m=(0.0, 0.0),
        altitude_m=alt,
        name=name,
        meta=meta,
        building_height_m=heights,
    )


def raytrace_command(
    scene: str,
    out: Path | None,
    cell_size_m: float,
    altitude_m: float | None,
    samples_per_tx: int,
    max_depth: int,
) -> RadioMap:
    """CLI entry: ray-trace ``scene`` and write it to ``out`` (``None``: the shipped file)."""
    rmap = raytrace_radiomap(
        scene,
        cell_size_m=cell_size_m,
        altitude_m=altitude_m,
        samples_per_tx=samples_per_tx,
        max_depth=max_depth,
    )
    path = child(SHIPPED_DIR, scene, ".npz") if out is None else Path(out)
    rmap.save(path)
    return rmap
