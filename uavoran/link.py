"""The UAV O-RU to ground-user link budget, and the demand settings built on it (light:
numpy only; the search for p* is :mod:`uavoran.demand`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uavoran.radio.pathloss import free_space_db, thermal_noise_dbm


@dataclass(frozen=True)
class AirToGroundLink:
    """UAV O-RU -> ground user link budget.

    Attributes:
        tx_power_dbm: UAV O-RU transmit power [dBm] (0.1 W, like a ground O-RU sector).
        frequency_hz: carrier frequency [Hz].
        bandwidth_hz: channel bandwidth [Hz].
        noise_figure_db: user receiver noise figure [dB].
        los_a, los_b: parameters of the LoS probability ``1 / (1 + a exp(-b (theta - a)))``
            with the elevation theta in degrees (urban: 9.61, 0.16).
        excess_los_db, excess_nlos_db: mean excess loss over free space [dB] (urban: 1, 20).
        interference_dbm: interference from the terrestrial network [dBm]; None for none.
        user_height_m: height of the user's antenna [m].
    """

    tx_power_dbm: float = 20.0
    frequency_hz: float = 2.0e9
    bandwidth_hz: float = 10.0e6
    noise_figure_db: float = 9.0
    los_a: float = 9.61
    los_b: float = 0.16
    excess_los_db: float = 1.0
    excess_nlos_db: float = 20.0
    interference_dbm: float | None = None
    user_height_m: float = 1.5

    def sinr_db(self, horizontal_m: np.ndarray, altitude_m: float) -> np.ndarray:
        """SINR [dB] at users ``horizontal_m`` away from a UAV at ``altitude_m`` [m]."""
        dz = altitude_m - self.user_height_m
        horizontal = np.asarray(horizontal_m, dtype=np.float64)
        theta_deg = np.rad2deg(np.arctan2(dz, horizontal))
        p_los = 1.0 / (1.0 + self.los_a * np.exp(-self.los_b * (theta_deg - self.los_a)))
        loss_db = (
            free_space_db(np.hypot(horizontal, dz), self.frequency_hz)
            + p_los * self.excess_los_db
            + (1.0 - p_los) * self.excess_nlos_db
        )
        noise_mw = 10.0 ** (thermal_noise_dbm(self.bandwidth_hz, self.noise_figure_db) / 10.0)
        if self.interference_dbm is not None:
            noise_mw += 10.0 ** (self.interference_dbm / 10.0)
        return self.tx_power_dbm - loss_db - 10.0 * np.log10(noise_mw)

    def service_radius_m(self, altitude_m: float, sinr_threshold_db: float) -> float:
        """Largest horizontal distance [m] at which the SINR still meets the threshold.

        0 when even the user right below misses it. Found by bisection (SINR is monotone).
        """
        if self.sinr_db(np.array(0.0), altitude_m) < sinr_threshold_db:
            return 0.0
        lo, hi = 0.0, 1.0
        while self.sinr_db(np.array(hi), altitude_m) >= sinr_threshold_db and hi < 1e6:
            lo, hi = hi, hi * 2.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (
                (mid, hi)
                if self.sinr_db(np.array(mid), altitude_m) >= sinr_threshold_db
                else (lo, mid)
            )
        return lo


@dataclass(frozen=True)
class DemandConfig:
    """Demand identification settings.

    Attributes:
        sinr_threshold_db: a user is served when its SINR meets this [dB].
        link: the air-to-ground link budget.
    """

    sinr_threshold_db: float = 15.0
    link: AirToGroundLink = field(default_factory=AirToGroundLink)
