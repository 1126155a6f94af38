"""Demand identification: from user positions to the UAV position p* serving the most users.

The UAV O-RU serves ground users over an air-to-ground link: free-space loss plus an excess
loss averaged over the elevation-dependent LoS probability of ITU-R P.1410 statistics
(Al-Hourani's closed form), thermal noise, and optionally a fixed interference level from the
terrestrial network. The user's SINR falls monotonically with the horizontal distance, so the
search is a vectorised count over candidate positions; ties between candidates serving the
same number of users go to the one with the smallest mean squared distance to all users
(closest to the users' centroid, i.e. the largest margin), then to the lowest candidate index.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from uavoran.errors import UserError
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


@dataclass
class DemandResult:
    """The chosen UAV position and who it serves.

    Attributes:
        target_xy_m: p*'s horizontal position [m].
        altitude_m: p*'s altitude [m].
        served_users: number of users whose SINR meets the threshold.
        served_fraction: ``served_users / M``.
        user_sinr_db: SINR of every user at p* [dB].
        candidate_index: index of p* among the candidates.
    """

    target_xy_m: np.ndarray
    altitude_m: float
    served_users: int
    served_fraction: float
    user_sinr_db: np.ndarray
    candidate_index: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (the REST/CLI shape)."""
        return {
            "target": {
                "x_m": float(self.target_xy_m[0]),
                "y_m": float(self.target_xy_m[1]),
                "altitude_m": self.altitude_m,
            },
            "served_users": self.served_users,
            "served_fraction": self.served_fraction,
            "user_sinr_db": [round(float(v), 3) for v in self.user_sinr_db],
        }


@numba.njit(parallel=True, fastmath=True, cache=True)
def _best_candidates_kernel(users, cand, radius2):  # pragma: no cover - numba
    n_b, n_m = users.shape[0], users.shape[1]
    best = np.zeros(n_b, dtype=np.int64)
    served_best = np.zeros(n_b, dtype=np.int64)
    for b in numba.prange(n_b):
        top_served, top_d2 = -1, np.inf
        for c in range(cand.shape[0]):
            served, sum_d2 = 0, 0.0
            for m in range(n_m):
                dx = users[b, m, 0] - cand[c, 0]
                dy = users[b, m, 1] - cand[c, 1]
                d2 = dx * dx + dy * dy
                served += d2 <= radius2
                sum_d2 += d2
            # lexicographic: most served, then smallest mean squared distance, then lowest index
            if served > top_served or (served == top_served and sum_d2 < top_d2):
                top_served, top_d2, best[b] = served, sum_d2, c
        served_best[b] = top_served
    return best, served_best


def best_candidates(
    users_xy_m: np.ndarray, candidates_xy_m: np.ndarray, service_radius_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Batched core: for users ``(B, M, 2)`` and candidates ``(C, 2)`` [m], the index ``(B,)`` of
    the best candidate and the number of users it serves ``(B,)``."""
    return _best_candidates_kernel(
        np.ascontiguousarray(users_xy_m, dtype=np.float64),
        np.ascontiguousarray(candidates_xy_m, dtype=np.float64),
        float(service_radius_m) ** 2,
    )


def identify_target(
    users_xy_m: np.ndarray,
    candidates_xy_m: np.ndarray,
    altitude_m: float,
    config: DemandConfig | None = None,
) -> DemandResult:
    """The candidate position maximising the number of served users (see module docstring).

    Args:
        users_xy_m: user positions ``(M, 2)`` [m].
        candidates_xy_m: admissible UAV positions ``(C, 2)`` [m] (free cells of the area).
        altitude_m: UAV altitude [m].
        config: threshold and link budget.
    """
    config = config or DemandConfig()
    users = np.asarray(users_xy_m, dtype=np.float64)
    cand = np.asarray(candidates_xy_m, dtype=np.float64)
    if users.ndim != 2 or users.shape[1] != 2 or len(users) == 0:
        raise UserError(
            f"users must be a non-empty list of (x_m, y_m) pairs, got shape {users.shape}"
        )
    if cand.ndim != 2 or cand.shape[1] != 2 or len(cand) == 0:
        raise UserError("no admissible candidate position for the UAV")
    radius = config.link.service_radius_m(altitude_m, config.sinr_threshold_db)
    best, served = best_candidates(users[None], cand, radius)
    target = cand[best[0]]
    sinr = config.link.sinr_db(np.hypot(*(users - target).T), altitude_m)
    return DemandResult(
        target_xy_m=target,
        altitude_m=float(altitude_m),
        served_users=int(served[0]),
        served_fraction=float(served[0]) / len(users),
        user_sinr_db=sinr,
        candidate_index=int(best[0]),
    )
