"""The trajectory cost of paper eq. 1, what every evaluation scores (light: numpy only)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavoran.errors import UserError


@dataclass(frozen=True)
class TrajectoryCost:
    """The trajectory cost of paper eq. 1: ``w1 * steps + w2 * expected outage events``.

    Attributes:
        step_weight: ``w1``, cost per step [1/step].
        outage_weight: ``w2``, cost per expected outage event, i.e. per unit of outage
            probability summed over the nodes entered.
    """

    step_weight: float = 1.0
    outage_weight: float = 10.0

    def __post_init__(self) -> None:
        for name in ("step_weight", "outage_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UserError(f"trajectory cost: {name} must be finite and >= 0, got {value}")

    def of(self, outage_along_path: np.ndarray) -> float:
        """Cost of a flown trajectory.

        Args:
            outage_along_path: outage probability of each node entered, in flight order, shape
                ``(steps,)`` (the start node excluded; every node entered, the final one
                included).

        Returns:
            ``step_weight * steps + outage_weight * outage_along_path.sum()``.
        """
        outage = np.asarray(outage_along_path, dtype=np.float64)
        if outage.ndim != 1:
            raise UserError(f"outage_along_path must be 1-D, got shape {outage.shape}")
        return float(self.step_weight * outage.size + self.outage_weight * outage.sum())
