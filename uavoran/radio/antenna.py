"""Ground O-RU antenna: 3GPP element pattern on a vertical uniform planar array.

Angles follow the SNARM convention: ``theta_deg`` is measured from the zenith-pointing array
axis so that 90 deg is the horizon (values below 90 look up, above 90 look down), ``phi_deg``
is the azimuth relative to the sector boresight, wrapped to (-180, 180].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArrayConfig:
    """A 1 (H) x N (V) uniform planar array with a 3GPP element pattern.

    Attributes:
        n_vertical: number of vertical elements.
        spacing_wavelengths: element spacing [wavelengths].
        tilt_theta_deg: electrical steering angle, 90 = horizon, 100 = 10 deg below it [deg].
        element_gain_max_dbi: maximum element gain G_max [dBi].
        beamwidth_3db_deg: 3 dB beamwidth of the element pattern [deg].
        max_attenuation_db: maximum attenuation A_m [dB].
    """

    n_vertical: int = 8
    spacing_wavelengths: float = 0.5
    tilt_theta_deg: float = 100.0
    element_gain_max_dbi: float = 8.0
    beamwidth_3db_deg: float = 65.0
    max_attenuation_db: float = 30.0


def element_gain_db(theta_deg: np.ndarray, phi_deg: np.ndarray, cfg: ArrayConfig) -> np.ndarray:
    """3GPP element gain ``G = G_max - min(-(A_H + A_V), A_m)`` [dBi]."""
    a_h = -np.minimum(12.0 * (phi_deg / cfg.beamwidth_3db_deg) ** 2, cfg.max_attenuation_db)
    a_v = -np.minimum(
        12.0 * ((theta_deg - 90.0) / cfg.beamwidth_3db_deg) ** 2, cfg.max_attenuation_db
    )
    return cfg.element_gain_max_dbi - np.minimum(-(a_h + a_v), cfg.max_attenuation_db)


def array_gain_db(theta_deg: np.ndarray, phi_deg: np.ndarray, cfg: ArrayConfig) -> np.ndarray:
    """Total gain of the steered vertical array: element gain times ``|AF|^2`` [dBi].

    The array factor uses unit-norm weights ``w_n = exp(-j 2 pi d n cos(theta_tilt)) / sqrt(N)``
    so that ``|AF|^2`` peaks at ``N`` in the steering direction.
    """
    theta = np.deg2rad(theta_deg)
    tilt = np.deg2rad(cfg.tilt_theta_deg)
    n = np.arange(cfg.n_vertical)
    psi = 2.0 * np.pi * cfg.spacing_wavelengths * (np.cos(tilt) - np.cos(theta))
    af = np.exp(1j * np.multiply.outer(psi, n)).sum(axis=-1) / np.sqrt(cfg.n_vertical)
    return element_gain_db(theta_deg, phi_deg, cfg) + 10.0 * np.log10(
        np.maximum(np.abs(af) ** 2, 1e-30)
    )
