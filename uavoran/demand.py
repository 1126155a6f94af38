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

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from uavoran.errors import UserError
from uavoran.link import DemandConfig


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
