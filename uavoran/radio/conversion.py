"""Shared post-processing of measured or ray-traced SINR grids: gap filling, rescaling and
SINR -> outage conversion (the paper's pipeline for its Wireless InSite maps)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import interpolate, ndimage, stats


def fill_gaps_median(values: np.ndarray, valid: npt.ArrayLike | None = None) -> np.ndarray:
    """Replace missing entries (NaN, +-inf, or ``~valid``) by the median of the valid ones.

    Raises ValueError when no entry is valid.
    """
    out = np.array(values, dtype=np.float64, copy=True)
    ok = np.isfinite(out) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(out))
    if not ok.any():
        raise ValueError("no valid value to fill the gaps with")
    out[~ok] = np.median(out[ok])
    return out


INTERPOLATION = "linear between the nearest present cells (Delaunay), nearest outside their hull"
"""How :func:`fill_gaps_interpolated` fills a gap, in words (written into import reports)."""


def fill_gaps_interpolated(values: np.ndarray, valid: npt.ArrayLike | None = None) -> np.ndarray:
    """Replace missing entries of a 2-D grid (NaN, +-inf, or ``~valid``) by spatial
    interpolation over the valid ones: linear inside the convex hull of the valid cells, the
    nearest valid cell outside it (and everywhere when they are too few or collinear for a
    triangulation), so a gap takes its neighbours' values rather than the map's.

    Raises ValueError when no entry is valid.
    """
    out = np.array(values, dtype=np.float64, copy=True)
    ok = np.isfinite(out) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(out))
    if not ok.any():
        raise ValueError("no valid value to fill the gaps with")
    if ok.all():
        return out
    known = np.argwhere(ok)
    wanted = np.argwhere(~ok)
    nearest = interpolate.NearestNDInterpolator(known, out[ok])(wanted)
    try:
        linear = interpolate.LinearNDInterpolator(known, out[ok])(wanted)
    except Exception:  # scipy.spatial.QhullError: too few or collinear points
        linear = np.full(len(wanted), np.nan)
    out[~ok] = np.where(np.isfinite(linear), linear, nearest)
    return out


def rescale_grid(values: np.ndarray, shape: tuple[int, int], order: int = 1) -> np.ndarray:
    """Resample a 2-D grid to ``shape`` (``(ny, nx)``) by spline interpolation of ``order``."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape == tuple(shape):
        return values.copy()
    zoom = (shape[0] / values.shape[0], shape[1] / values.shape[1])
    out = ndimage.zoom(values, zoom, order=order, mode="nearest", grid_mode=True)
    return out[: shape[0], : shape[1]]


def sinr_to_outage(
    sinr_db: np.ndarray, threshold_db: float = 0.0, k_factor_db: float | None = None
) -> np.ndarray:
    """Outage probability ``P(SINR * |h|^2 < threshold)`` under small-scale fading.

    A ray-traced or measured SINR is the local mean; the fading around it is Rayleigh
    (``k_factor_db=None``): ``P = 1 - exp(-threshold / SINR)``, or Rician with the given K
    factor: ``|h|^2 (2 (K + 1))`` is non-central chi-square with 2 degrees of freedom and
    non-centrality ``2K``.
    """
    ratio = 10.0 ** ((threshold_db - np.asarray(sinr_db, dtype=np.float64)) / 10.0)
    if k_factor_db is None:
        return -np.expm1(-ratio)
    k = 10.0 ** (k_factor_db / 10.0)
    return stats.ncx2.cdf(2.0 * (k + 1.0) * ratio, df=2, nc=2.0 * k)
