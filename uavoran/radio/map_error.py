"""Map error: the radio map a UAV is given is a prediction, and the one that produces outage
differs from it.

Convention, everywhere in the project: a scenario's radio map is the map the UAV is **given**
(the prediction every planner, observation and service sees); the **true** map, the one that
produces outage in the environment's dynamics and rewards and that evaluations score, is the
given map with the error applied. With an error of 0 dB the two are the same map, bit for bit.

The error model (Gudmundson's): a spatially correlated log-normal error on SINR, i.e. a
stationary Gaussian random field ``e`` in dB with standard deviation ``db`` and exponential
autocorrelation ``exp(-d / corr_m)`` (``d``: distance between cell centres [m]). The true
SINR is ``sinr_db + e``. The field is drawn on the map's grid by circulant embedding: the
exponential covariance on a periodic grid at least twice the map's size in each direction,
diagonalised by one 2-D FFT, so a draw costs two FFTs of that grid. Where the embedding has
negative eigenvalues (a decorrelation distance comparable to the map's size) the grid is
enlarged, up to 8 times the map's size, and what remains negative is set to 0 (the field's
variance then falls short of ``db**2`` by the clipped fraction).

The field is a fixed "world" per seed: it is drawn from ``seed`` and the map's name
(:func:`world_rng`), so every arm of a comparison, every process and every run flies the same
truth, and the cities of a pool get independent fields.

The outage of the true map: a simulated city's outage mixes LoS (Rician) and NLoS (Rayleigh)
fading, so it is not one function of ``sinr_db``. The rule used is exact at 0 dB and follows
the Rayleigh form ``P = 1 - exp(-r)`` (``r = threshold / mean SINR``): per cell,
``r = -log1p(-P)`` from the given outage ``P``, then the true outage is
``-expm1(-r * 10**(-e / 10))``. A SINR raised by ``e`` dB lowers the outage, lowered raises
it; 0 and 1 stay 0 and 1. No-fly cells are unchanged.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace

import numpy as np

from uavoran.errors import UserError
from uavoran.radio.radiomap import RadioMap

DEFAULT_CORR_M = 50.0
"""Decorrelation distance of the error when none is given [m] (Gudmundson's urban figure)."""
REALISTIC_MAP_ERROR = {"map_error_db": 6.0, "map_error_corr_m": DEFAULT_CORR_M}
"""The map error of the transfer study and the demo unless the command line sets one (the
env settings): the map the UAV is given is wrong by 6 dB at 50 m, as a real radio map is."""
MAX_EMBEDDING_FACTOR = 8
"""The periodic grid of the circulant embedding is at most this many times the map's size in
each direction."""


@dataclass(frozen=True)
class MapError:
    """The error between the map the UAV is given and the true one (see the module docstring).

    Attributes:
        db: standard deviation of the SINR error [dB]; 0: the true map is the given map.
        corr_m: decorrelation distance D of the error's autocorrelation ``exp(-d / D)`` [m].
        seed: which error field (the "world"); with the map's name it seeds the draw.
    """

    db: float = 0.0
    corr_m: float = DEFAULT_CORR_M
    seed: int = 0

    def __post_init__(self) -> None:
        check_map_error(self.db, self.corr_m, self.seed)

    @property
    def active(self) -> bool:
        """Whether there is an error at all (``db > 0``)."""
        return self.db > 0

    def to_dict(self) -> dict[str, float | int]:
        """JSON-able form: ``db``, ``corr_m``, ``seed``."""
        return {"db": float(self.db), "corr_m": float(self.corr_m), "seed": int(self.seed)}


def check_map_error(db: object, corr_m: object, seed: object, prefix: str = "map_error_") -> None:
    """:class:`UserError` (one line naming the field ``{prefix}db``, ``{prefix}corr_m`` or
    ``{prefix}seed``) unless ``db`` is a finite number >= 0, ``corr_m`` a finite number > 0 and
    ``seed`` an integer >= 0; None passes (a setting left to its default)."""
    for name, value, strict in (("db", db, False), ("corr_m", corr_m, True)):
        if value is None:
            continue
        number = _finite(value)
        if number is None or number < 0 or (strict and number == 0):
            bound = "> 0" if strict else ">= 0"
            unit = "dB" if name == "db" else "m"
            raise UserError(
                f"{prefix}{name} must be a finite number {bound} [{unit}], got {value!r}"
            )
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise UserError(f"{prefix}seed must be an integer >= 0, got {seed!r}")


def _finite(value: object) -> float | None:
    """``value`` as a float if it is a finite number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return None
    return float(value)


def world_rng(seed: int, name: str) -> np.random.Generator:
    """The generator of the error field of seed ``seed`` on the map called ``name``."""
    return np.random.default_rng([int(seed), zlib.crc32(name.encode("utf-8"))])


def exponential_field(
    shape: tuple[int, int], cell_size_m: float, corr_m: float, rng: np.random.Generator
) -> np.ndarray:
    """A zero-mean, unit-variance Gaussian random field ``(ny, nx)`` on a grid of
    ``cell_size_m`` cells whose correlation between two cells ``d`` metres apart is
    ``exp(-d / corr_m)`` (circulant embedding, see the module docstring)."""
    ny, nx = shape
    d_cells = corr_m / cell_size_m
    factor = 2
    while True:
        my, mx = _embedding_size(ny, d_cells, factor), _embedding_size(nx, d_cells, factor)
        ly = np.minimum(np.arange(my), my - np.arange(my))  # wrapped lags [cells]
        lx = np.minimum(np.arange(mx), mx - np.arange(mx))
        distance = np.hypot(ly[:, None], lx[None, :])
        eigen = np.fft.fft2(np.exp(-distance / d_cells)).real
        if eigen.min() >= -1e-9 * eigen.max() or factor >= MAX_EMBEDDING_FACTOR:
            break
        factor *= 2
    eigen = np.clip(eigen, 0.0, None)
    noise = rng.standard_normal((my, mx)) + 1j * rng.standard_normal((my, mx))
    field = np.fft.fft2(np.sqrt(eigen / (my * mx)) * noise).real
    return np.ascontiguousarray(field[:ny, :nx])


def _embedding_size(n: int, d_cells: float, factor: int) -> int:
    """One side of the periodic grid: ``factor`` times the map's side, or the map's side plus
    ``factor`` decorrelation distances if that is more (at most :data:`MAX_EMBEDDING_FACTOR`
    times the side), even. Any side of at least twice the map's makes the covariance among the
    map's cells exact; a larger one keeps the embedding's eigenvalues non-negative."""
    side = min(max(factor * n, n + math.ceil(factor * d_cells)), MAX_EMBEDDING_FACTOR * n)
    return side + side % 2


def error_field_db(radio_map: RadioMap, error: MapError) -> np.ndarray:
    """The SINR error ``e`` [dB] of ``error`` on ``radio_map``'s grid, ``(ny, nx)`` float64
    (true SINR = given SINR + e); zeros without an error."""
    if not error.active:
        return np.zeros(radio_map.shape)
    rng = world_rng(error.seed, radio_map.name)
    unit = exponential_field(radio_map.shape, radio_map.cell_size_m, error.corr_m, rng)
    return error.db * unit


def erred_outage(outage: np.ndarray, error_db: np.ndarray) -> np.ndarray:
    """The outage probability under a SINR raised by ``error_db`` [dB] (see the module
    docstring's rule), float64 in [0, 1]."""
    p = np.clip(np.asarray(outage, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        rate = -np.log1p(-p)  # inf where p == 1
        scaled = rate * np.power(10.0, -np.asarray(error_db, dtype=np.float64) / 10.0)
    # 0 and 1 stay 0 and 1 whatever the error (no 0 * inf)
    scaled = np.where(rate == 0, 0.0, np.where(np.isinf(rate), np.inf, scaled))
    return np.clip(-np.expm1(-scaled), 0.0, 1.0)


def true_map(radio_map: RadioMap, error: MapError) -> RadioMap:
    """The true map of the given ``radio_map``: ``radio_map`` itself without an error (so the
    true map is the given one bit for bit), else a copy with SINR plus the error field and the
    outage recomputed from it (no-fly cells kept as they are); its ``meta`` records the error
    (``map_error``: ``db``, ``corr_m``, ``seed``)."""
    if not error.active:
        return radio_map
    e = error_field_db(radio_map, error)
    outage = erred_outage(radio_map.outage, e)
    nofly = radio_map.nofly
    outage[nofly] = radio_map.outage[nofly]
    return replace(
        radio_map,
        sinr_db=radio_map.sinr_db.astype(np.float64) + e,
        outage=outage,
        meta={**radio_map.meta, "map_error": error.to_dict()},
    )
