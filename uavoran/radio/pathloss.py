"""Path loss models (3GPP TR 36.777 UMa for aerial UEs, and an air-to-ground model)."""

from __future__ import annotations

import numpy as np

SPEED_OF_LIGHT_M_S = 299_792_458.0


def uma_av_los_db(distance_3d_m: np.ndarray, frequency_ghz: float) -> np.ndarray:
    """TR 36.777 UMa-AV LoS path loss for 22.5 m < h_UT <= 300 m [dB]."""
    return 28.0 + 22.0 * np.log10(distance_3d_m) + 20.0 * np.log10(frequency_ghz)


def uma_av_nlos_db(
    distance_3d_m: np.ndarray, uav_height_m: float | np.ndarray, frequency_ghz: float
) -> np.ndarray:
    """TR 36.777 UMa-AV NLoS path loss for 10 m < h_UT <= 100 m (used up to 300 m) [dB]."""
    return (
        -17.5
        + (46.0 - 7.0 * np.log10(uav_height_m)) * np.log10(distance_3d_m)
        + 20.0 * np.log10(40.0 * np.pi * frequency_ghz / 3.0)
    )


def free_space_db(distance_3d_m: np.ndarray, frequency_hz: float) -> np.ndarray:
    """Free-space path loss ``20 log10(4 pi d f / c)`` [dB]."""
    return 20.0 * np.log10(
        4.0 * np.pi * np.asarray(distance_3d_m) * frequency_hz / SPEED_OF_LIGHT_M_S
    )


def thermal_noise_dbm(bandwidth_hz: float, noise_figure_db: float) -> float:
    """Receiver noise power ``-174 dBm/Hz + 10 log10(B) + NF`` [dBm]."""
    return -174.0 + 10.0 * np.log10(bandwidth_hz) + noise_figure_db
