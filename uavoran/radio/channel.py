"""Ground O-RU to UAV channel and the simulated-city radio map (SNARM's model, vectorised).

Per grid point and per sector: 3GPP TR 36.777 UMa-AV LoS/NLoS path loss (LoS decided
geometrically against the building height map), the steered 1x8 array gain, and small-scale
fading (Rician K = 15 dB on LoS links, Rayleigh on NLoS). The SIR of sector m in one fading
sample is ``S_m / (sum_j S_j - S_m)`` (+ noise when configured). The UAV attaches to the best
sector, the one with the lowest outage probability, and the map's outage is that sector's
``P(SIR < threshold)``, estimated by Monte Carlo over ``fading_samples`` draws.

The fading draws are common random numbers: one ``(samples, sectors)`` table of Rician and one
of Rayleigh power gains serves every grid point. Each point's estimate is still an unbiased
Monte Carlo estimate over independent draws; neighbouring points just share them, which makes
the map smooth instead of speckled and the whole 201 x 201 x 21 computation one fused kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from uavoran.radio.antenna import ArrayConfig, array_gain_db
from uavoran.radio.pathloss import uma_av_los_db, uma_av_nlos_db

SNARM_SITES_M: tuple[tuple[float, float], ...] = (
    (1000.0, 1000.0),
    (1577.4, 1333.0),
    (1000.0, 1666.7),
    (422.6, 1333.3),
    (422.6, 666.7),
    (1000.0, 333.3),
    (1577.4, 666.7),
)
"""SNARM's seven ground sites on a 2 x 2 km area [m]."""


@dataclass(frozen=True)
class SiteLayout:
    """Ground O-RU sites, each with sectors at the given boresights.

    Attributes:
        positions_m: ``(x, y)`` of each site [m].
        height_m: antenna height above ground [m].
        sector_boresights_deg: azimuth of each sector's boresight, 0 = +x axis [deg].
    """

    positions_m: tuple[tuple[float, float], ...] = SNARM_SITES_M
    height_m: float = 25.0
    sector_boresights_deg: tuple[float, ...] = (-120.0, 0.0, 120.0)

    def sites_xyz_m(self) -> np.ndarray:
        """``(S, 3)`` site positions [m]."""
        xy = np.asarray(self.positions_m, dtype=np.float64)
        return np.column_stack([xy, np.full(len(xy), self.height_m)])


@dataclass(frozen=True)
class ChannelConfig:
    """Link parameters of the ground network.

    Attributes:
        frequency_ghz: carrier frequency [GHz].
        tx_power_w: transmit power per sector [W].
        k_factor_db: Rician K factor of LoS links [dB].
        sir_threshold_db: outage threshold on the SIR (SINR with noise) [dB].
        fading_samples: Monte Carlo draws of small-scale fading per point.
        noise_dbm: receiver noise power [dBm]; None for interference only (SIR).
        array: antenna array of every sector.
    """

    frequency_ghz: float = 2.0
    tx_power_w: float = 0.1
    k_factor_db: float = 15.0
    sir_threshold_db: float = 0.0
    fading_samples: int = 1000
    noise_dbm: float | None = None
    array: ArrayConfig = field(default_factory=ArrayConfig)


def mean_received_power_w(
    points_m: np.ndarray,
    sites_m: np.ndarray,
    los: np.ndarray,
    layout: SiteLayout,
    ch: ChannelConfig,
) -> np.ndarray:
    """Large-scale received power ``(P, S * sectors)`` [W] at points ``(P, 3)`` from every sector.

    ``los`` is ``(P, S)``; column ``s * n_sectors + k`` is sector ``k`` of site ``s``.
    """
    d = points_m[:, None, :] - sites_m[None, :, :]
    horizontal_m = np.hypot(d[..., 0], d[..., 1])
    distance_m = np.sqrt(horizontal_m**2 + d[..., 2] ** 2)
    theta_deg = 90.0 + np.rad2deg(np.arctan2(-d[..., 2], horizontal_m))
    azimuth_deg = np.rad2deg(np.arctan2(d[..., 1], d[..., 0]))
    boresight = np.asarray(layout.sector_boresights_deg)
    phi_deg = (azimuth_deg[..., None] - boresight + 180.0) % 360.0 - 180.0
    gain_db = array_gain_db(theta_deg[..., None], phi_deg, ch.array)
    loss_db = np.where(
        los,
        uma_av_los_db(distance_m, ch.frequency_ghz),
        uma_av_nlos_db(distance_m, points_m[:, None, 2], ch.frequency_ghz),
    )
    power_w = ch.tx_power_w * 10.0 ** ((gain_db - loss_db[..., None]) / 10.0)
    return power_w.reshape(len(points_m), -1)


def fading_power_gains(
    n_samples: int, n_sectors: int, k_factor_db: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Unit-mean small-scale power gains ``|h|^2``: Rician and Rayleigh, ``(samples, sectors)``."""
    k = 10.0 ** (k_factor_db / 10.0)
    z = (
        rng.standard_normal((2, n_samples, n_sectors))
        + 1j * rng.standard_normal((2, n_samples, n_sectors))
    ) / np.sqrt(2.0)
    rician = np.abs(np.sqrt(k / (k + 1.0)) + np.sqrt(1.0 / (k + 1.0)) * z[0]) ** 2
    rayleigh = np.abs(z[1]) ** 2
    return rician, rayleigh


@numba.njit(parallel=True, fastmath=True, cache=True)
def _outage_kernel(power, los, rician, rayleigh, threshold, noise):  # pragma: no cover - numba
    # rician / rayleigh are (K, samples): every inner loop runs over contiguous samples.
    n_p, n_k = power.shape
    n_s = rician.shape[1]
    outage = np.empty(n_p, dtype=np.float64)
    best = np.empty(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        inst = np.empty((n_k, n_s), dtype=np.float64)
        total = np.full(n_s, noise)
        for k in range(n_k):
            gains = rician[k] if los[p, k] else rayleigh[k]
            for n in range(n_s):
                inst[k, n] = power[p, k] * gains[n]
                total[n] += inst[k, n]
        for n in range(n_s):
            total[n] *= threshold
        k_best, c_best = 0, n_s + 1
        for k in range(n_k):
            # SIR_k < threshold  <=>  S_k (1 + threshold) < threshold * total
            c = 0
            for n in range(n_s):
                c += inst[k, n] * (1.0 + threshold) < total[n]
            if c < c_best:
                k_best, c_best = k, c
        best[p] = k_best
        outage[p] = c_best / n_s
    return outage, best


def outage_probability(
    power_w: np.ndarray,
    los_sector: np.ndarray,
    rician: np.ndarray,
    rayleigh: np.ndarray,
    threshold_db: float,
    noise_w: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Monte Carlo outage of the best sector at each point.

    Args:
        power_w: mean received power ``(P, K)`` [W] from each of K sectors.
        los_sector: ``(P, K)`` LoS flags (Rician fading if True, Rayleigh otherwise).
        rician, rayleigh: unit-mean power gains ``(samples, K)``.
        threshold_db: SIR/SINR outage threshold [dB].
        noise_w: noise power [W].

    Returns:
        ``(outage, best_sector)``: the lowest per-sector outage probability ``(P,)`` and the index
        of that sector ``(P,)``.
    """
    return _outage_kernel(
        np.ascontiguousarray(power_w, dtype=np.float64),
        np.ascontiguousarray(los_sector),
        np.ascontiguousarray(rician.T, dtype=np.float64),
        np.ascontiguousarray(rayleigh.T, dtype=np.float64),
        float(10.0 ** (threshold_db / 10.0)),
        float(noise_w),
    )
