"""The twin's radio map: the map a UAV is given (a prediction), corrected by what flights
measured there.

Model. The true SINR of a cell is the given one plus the map error ``e``
(:mod:`uavoran.radio.map_error`: a stationary Gaussian field in dB, standard deviation
``sigma_db``, correlation ``exp(-d / corr_m)``). A UAV in the cell measures one fading draw of
it: ``m = s_given + e + f``, ``f = 10 log10(X)`` with ``X`` the small-scale power gain; under
Rayleigh fading (``X ~ Exp(1)``) ``f`` has mean :data:`RAYLEIGH_DB_MEAN` (-2.51 dB) and
standard deviation :data:`RAYLEIGH_DB_STD` (5.57 dB). So the residual
``r = m - s_given - E[f]`` observes ``e`` with independent noise of variance ``std_f**2``.

The measured layer (:class:`MeasuredLayer`) keeps, per cell of the map's grid, the count of
samples and the sum and sum of squares of their residuals: sufficient statistics, exact to
merge (two layers add), independent of the order the samples came in.

Fusion (:func:`fuse`) is simple kriging of ``e`` from the cells' mean residuals ``rbar_c``,
each with noise variance ``std_f**2 / n_c``:

- the mean ``e_hat = K[:, o] (K[o, o] + D)^-1 rbar_o`` (``K`` the field's covariance, ``o``
  the observed cells, ``D`` their noise), exact: the linear system is solved by conjugate
  gradients and every product with ``K`` is a circulant-embedding convolution (two FFTs of a
  grid twice the map's size), so nothing of size ``cells**2`` is ever formed;
- its standard deviation, per cell, from the :data:`NEIGHBOURS` observed cells nearest to it
  (local kriging: at least the exact posterior's, which uses every observation, so the
  uncertainty stated is never smaller than the exact one); a cell with no observation within
  ``3 corr_m`` keeps the prior's ``sigma_db``.

The fused map's SINR is ``s_given + e_hat``; its outage follows with the map-error rule
(:func:`~uavoran.radio.map_error.erred_outage`); no-fly cells keep the given map's values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from uavoran.radio.map_error import erred_outage
from uavoran.radio.radiomap import RadioMap

RAYLEIGH_DB_MEAN = -10.0 * np.euler_gamma / math.log(10.0)
"""Mean of ``10 log10(X)``, ``X ~ Exp(1)`` (a Rayleigh power gain) [dB]: -2.507."""
RAYLEIGH_DB_STD = 10.0 / math.log(10.0) * math.pi / math.sqrt(6.0)
"""Standard deviation of ``10 log10(X)``, ``X ~ Exp(1)`` [dB]: 5.570."""
NEIGHBOURS = 12
"""Observed cells each cell's standard deviation is computed from."""
CG_TOLERANCE = 1e-6
"""Relative residual at which the kriging system's conjugate gradients stop."""


@dataclass
class MeasuredLayer:
    """Per-cell sufficient statistics of the residuals measured on a map's grid.

    Attributes:
        count: samples per cell, ``(ny, nx)`` int64.
        sum_db: sum of the residuals [dB], ``(ny, nx)`` float64.
        sum_sq_db2: sum of their squares [dB^2], ``(ny, nx)`` float64.
    """

    count: np.ndarray
    sum_db: np.ndarray
    sum_sq_db2: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> MeasuredLayer:
        """A layer with no sample on a grid of ``shape``."""
        return cls(np.zeros(shape, np.int64), np.zeros(shape), np.zeros(shape))

    @classmethod
    def of_measurements(
        cls,
        prediction_db: np.ndarray,
        cells: np.ndarray,
        count: np.ndarray,
        sum_db: np.ndarray,
        sum_sq_db2: np.ndarray,
        fading_mean_db: float = RAYLEIGH_DB_MEAN,
    ) -> MeasuredLayer:
        """The residual layer of per-cell statistics of the measured SINR (the SDL's
        MeasuredLayer: row-major ``cells``, their ``count``, sum and sum of squares [dB])
        against the map the measurements are compared with, ``prediction_db`` ``(ny, nx)``:
        ``r = m - prediction - fading_mean_db``, so ``sum r = sum m - n o`` and
        ``sum r^2 = sum m^2 - 2 o sum m + n o^2`` with ``o = prediction + fading_mean_db``."""
        prediction = np.asarray(prediction_db, np.float64)
        layer = cls.empty(prediction.shape)
        flat = np.asarray(cells, np.int64)
        if flat.size and (flat.min() < 0 or flat.max() >= prediction.size):
            raise ValueError(f"a cell lies outside the {prediction.shape} grid")
        n = np.asarray(count, np.float64)
        total, squares = np.asarray(sum_db, np.float64), np.asarray(sum_sq_db2, np.float64)
        offset = prediction.reshape(-1)[flat] + fading_mean_db
        layer.count.reshape(-1)[flat] = np.asarray(count, np.int64)
        layer.sum_db.reshape(-1)[flat] = total - n * offset
        layer.sum_sq_db2.reshape(-1)[flat] = squares - 2.0 * offset * total + n * offset**2
        return layer

    @property
    def shape(self) -> tuple[int, int]:
        """The grid's ``(ny, nx)``."""
        return self.count.shape  # type: ignore[return-value]

    @property
    def samples(self) -> int:
        """Samples in all."""
        return int(self.count.sum())

    def add(self, cells: np.ndarray, residual_db: np.ndarray) -> None:
        """Count one residual [dB] for each ``(iy, ix)`` row of ``cells`` (repeats allowed)."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        residual_db = np.asarray(residual_db, dtype=np.float64).reshape(-1)
        if len(cells) != len(residual_db):
            raise ValueError(f"{len(cells)} cells and {len(residual_db)} residuals")
        if not np.isfinite(residual_db).all():
            raise ValueError("residuals must be finite")
        ny, nx = self.shape
        iy, ix = cells[:, 0], cells[:, 1]
        if ((iy < 0) | (iy >= ny) | (ix < 0) | (ix >= nx)).any():
            raise ValueError(f"a cell lies outside the {ny} x {nx} grid")
        np.add.at(self.count, (iy, ix), 1)
        np.add.at(self.sum_db, (iy, ix), residual_db)
        np.add.at(self.sum_sq_db2, (iy, ix), residual_db**2)

    def merged(self, other: MeasuredLayer) -> MeasuredLayer:
        """The layer of both layers' samples."""
        if other.shape != self.shape:
            raise ValueError(f"grids differ: {self.shape} and {other.shape}")
        return MeasuredLayer(
            self.count + other.count,
            self.sum_db + other.sum_db,
            self.sum_sq_db2 + other.sum_sq_db2,
        )

    def mean_db(self) -> np.ndarray:
        """Each cell's mean residual [dB] (NaN where no sample)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.count > 0, self.sum_db / np.maximum(self.count, 1), np.nan)


def measure(
    true_sinr_db: np.ndarray, true_outage: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """What a UAV measures at cells of the true map: one Rayleigh power gain ``X ~ Exp(1)``
    per sample; the measured SINR ``true_sinr_db + 10 log10(X)`` [dB], and whether it was in
    outage, ``X < -log(1 - P)`` (``P`` the cell's true outage probability, so outage comes
    with exactly that probability, and with the same draw as the SINR)."""
    gain = rng.exponential(size=np.shape(true_sinr_db))
    p = np.clip(np.asarray(true_outage, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        rate = -np.log1p(-p)  # inf where P == 1: always in outage
    return np.asarray(true_sinr_db, np.float64) + 10.0 * np.log10(gain), gain < rate


def residuals_db(
    measured_sinr_db: np.ndarray, given_sinr_db: np.ndarray, fading_mean_db: float
) -> np.ndarray:
    """What a sample says of the map error: measured minus given minus the fading's mean."""
    return np.asarray(measured_sinr_db, float) - np.asarray(given_sinr_db, float) - fading_mean_db


@dataclass(frozen=True)
class FusedMap:
    """The given map corrected by the measured layer.

    Attributes:
        radio_map: the fused map (SINR and outage); ``meta["fusion"]`` says how it was made.
        error_db: the estimated map error ``e_hat`` [dB], ``(ny, nx)``.
        std_db: its standard deviation [dB], ``(ny, nx)``.
        cells_observed: cells with at least one sample.
        cg_iterations: the conjugate gradients' iterations.
    """

    radio_map: RadioMap
    error_db: np.ndarray
    std_db: np.ndarray
    cells_observed: int
    cg_iterations: int


class _Covariance:
    """Products with the field's covariance ``sigma^2 exp(-d / corr_m)`` over a map's cells,
    by convolution on a periodic grid twice the map's size (exact among the map's cells)."""

    def __init__(self, shape: tuple[int, int], cell_size_m: float, sigma_db: float, corr_m: float):
        ny, nx = shape
        self.shape, self._padded = shape, (2 * ny, 2 * nx)
        ly = np.minimum(np.arange(2 * ny), 2 * ny - np.arange(2 * ny))
        lx = np.minimum(np.arange(2 * nx), 2 * nx - np.arange(2 * nx))
        distance_m = np.hypot(ly[:, None], lx[None, :]) * cell_size_m
        self._kernel = np.fft.rfft2(sigma_db**2 * np.exp(-distance_m / corr_m))

    def apply(self, grid: np.ndarray) -> np.ndarray:
        """``K @ grid`` over the map's cells, ``(ny, nx)``."""
        ny, nx = self.shape
        spectrum = np.fft.rfft2(grid, s=self._padded)
        return np.fft.irfft2(spectrum * self._kernel, s=self._padded)[:ny, :nx]


def fuse(
    given: RadioMap,
    layer: MeasuredLayer,
    sigma_db: float,
    corr_m: float,
    noise_std_db: float = RAYLEIGH_DB_STD,
) -> FusedMap:
    """The given map corrected by ``layer`` (module docstring): simple kriging of the map
    error of prior standard deviation ``sigma_db`` [dB] and decorrelation distance ``corr_m``
    [m] from the cells' mean residuals, each sample's noise ``noise_std_db`` [dB]."""
    if layer.shape != given.shape:
        raise ValueError(f"the layer's grid {layer.shape} is not the map's {given.shape}")
    if not (sigma_db > 0 and corr_m > 0 and noise_std_db > 0):
        raise ValueError("sigma_db, corr_m and noise_std_db must be > 0")
    observed = layer.count > 0
    n_obs = int(observed.sum())
    if n_obs == 0:
        error = np.zeros(given.shape)
        std = np.full(given.shape, float(sigma_db))
        return FusedMap(_fused(given, error, layer), error, std, 0, 0)
    cov = _Covariance(given.shape, given.cell_size_m, sigma_db, corr_m)
    noise = noise_std_db**2 / layer.count[observed]
    rbar = layer.mean_db()[observed]
    alpha, iterations = _solve(cov, observed, noise, rbar)
    weights = np.zeros(given.shape)
    weights[observed] = alpha
    error = cov.apply(weights)
    std = _local_std(given, observed, noise, sigma_db, corr_m)
    return FusedMap(_fused(given, error, layer), error, std, n_obs, iterations)


def _solve(
    cov: _Covariance, observed: np.ndarray, noise: np.ndarray, rhs: np.ndarray
) -> tuple[np.ndarray, int]:
    """``(K[o, o] + diag(noise))^-1 rhs`` by conjugate gradients (Jacobi-preconditioned)."""
    if not rhs.any():  # no residual: the error estimated is 0 everywhere
        return np.zeros_like(rhs), 0
    grid = np.zeros(cov.shape)

    def matvec(x: np.ndarray) -> np.ndarray:
        grid[observed] = x
        return cov.apply(grid)[observed] + noise * x

    diagonal = cov.apply(_unit(cov.shape))[0, 0] + noise  # K's diagonal: sigma^2
    x = np.zeros_like(rhs)
    r = rhs.copy()
    z = r / diagonal
    p = z.copy()
    rz = float(r @ z)
    target = CG_TOLERANCE * float(np.linalg.norm(rhs))
    for iteration in range(1, 10 * len(rhs) + 1):
        q = matvec(p)
        step = rz / float(p @ q)
        x += step * p
        r -= step * q
        if float(np.linalg.norm(r)) <= target:
            return x, iteration
        z = r / diagonal
        rz, rz_old = float(r @ z), rz
        p = z + (rz / rz_old) * p
    return x, iteration


def _unit(shape: tuple[int, int]) -> np.ndarray:
    grid = np.zeros(shape)
    grid[0, 0] = 1.0
    return grid


def _local_std(
    given: RadioMap, observed: np.ndarray, noise: np.ndarray, sigma_db: float, corr_m: float
) -> np.ndarray:
    """Each cell's kriging standard deviation from its :data:`NEIGHBOURS` nearest observed
    cells within ``3 corr_m`` (the prior's ``sigma_db`` where none is)."""
    from scipy.spatial import cKDTree

    obs_xy = np.argwhere(observed)[:, ::-1] * given.cell_size_m
    ny, nx = given.shape
    iy, ix = np.mgrid[0:ny, 0:nx]
    cells_xy = np.stack([ix.ravel(), iy.ravel()], axis=1) * given.cell_size_m
    k = min(NEIGHBOURS, len(obs_xy))
    distance, nearest = cKDTree(obs_xy).query(cells_xy, k=k, distance_upper_bound=3 * corr_m)
    distance, nearest = distance.reshape(-1, k), nearest.reshape(-1, k)
    variance = np.full(len(cells_xy), sigma_db**2)
    near = np.flatnonzero(np.isfinite(distance[:, 0]))
    for chunk in np.array_split(near, max(1, len(near) // 4096)):
        d, valid = distance[chunk], np.isfinite(distance[chunk])
        idx = np.where(valid, nearest[chunk], 0)
        points = obs_xy[idx]  # (cells, k, 2)
        delta = points[:, :, None, :] - points[:, None, :, :]
        pair_m = np.hypot(delta[..., 0], delta[..., 1])
        both = valid[:, :, None] & valid[:, None, :]
        gram = np.where(both, sigma_db**2 * np.exp(-pair_m / corr_m), 0.0)
        # an absent neighbour (fewer than k in range) gets a unit diagonal and no weight
        gram[:, np.arange(k), np.arange(k)] += np.where(valid, noise[idx], 1.0)
        cross = np.where(valid, sigma_db**2 * np.exp(-np.where(valid, d, 0.0) / corr_m), 0.0)
        weights = np.linalg.solve(gram, cross[..., None])[..., 0]
        variance[chunk] = sigma_db**2 - np.einsum("ck,ck->c", weights, cross)
    return np.sqrt(np.clip(variance, 0.0, None)).reshape(ny, nx)


def _fused(given: RadioMap, error_db: np.ndarray, layer: MeasuredLayer) -> RadioMap:
    nofly = given.nofly
    error = np.where(nofly, 0.0, error_db)
    outage = erred_outage(given.outage, error)
    outage[nofly] = given.outage[nofly]
    meta = {
        **given.meta,
        "fusion": {"samples": layer.samples, "cells": int((layer.count > 0).sum())},
    }
    return replace(
        given, sinr_db=given.sinr_db.astype(np.float64) + error, outage=outage, meta=meta
    )
