"""One evaluation of a run, the one record of it everywhere: when it was taken (training
episodes, time and energy then, the exploration rate), the weights it scores while the run
may still save them, and its score once it is in. ``summary.json`` keeps the curve point
(:meth:`Evaluation.to_dict`), which the studies read back (``Evaluation(**point)``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the record itself loads neither torch nor the simulator
    import torch

    from uavoran.agent.evaluation import EvaluationResult

POINT = (
    "episode",
    "train_time_s",
    "energy_wh",
    "train_cpu_s",
    "success_rate",
    "optimality_gap",
)
"""What a run's summary records of each evaluation."""


@dataclass
class Evaluation:
    """One evaluation of a run's greedy policy.

    Attributes:
        episode: training episodes finished when it was taken.
        train_time_s: training time then [s], evaluations excluded.
        energy_wh: training energy then [Wh], evaluations excluded.
        success_rate: its greedy success (NaN until scored).
        optimality_gap: its optimality gap, failures charged their cost-to-go (NaN until
            scored; :mod:`uavoran.agent.evaluation`).
        train_cpu_s: training CPU seconds of the training process then (user + system, every
            thread; evaluations excluded; NaN in a point read back from a summary written
            before it was recorded).
        epsilon: the exploration rate then.
        result: its whole score, once in (None in a point read back from a summary).
        state: the policy network's weights it scores (None in a point read back).
    """

    episode: int
    train_time_s: float
    energy_wh: float
    success_rate: float = math.nan
    optimality_gap: float = math.nan
    train_cpu_s: float = math.nan
    epsilon: float = 0.0
    result: EvaluationResult | None = field(default=None, repr=False)
    state: dict[str, torch.Tensor] | None = field(default=None, repr=False, compare=False)

    @property
    def score(self) -> EvaluationResult:
        """Its whole score (RuntimeError before it is scored)."""
        if self.result is None:
            raise RuntimeError(f"the evaluation at episode {self.episode} is not scored yet")
        return self.result

    def scored(self, result: EvaluationResult) -> None:
        """Record its score."""
        self.result = result
        self.success_rate, self.optimality_gap = result.success_rate, result.optimality_gap

    def converged(self, success_threshold: float, gap_threshold: float) -> bool:
        """The convergence test (:mod:`uavoran.agent.convergence`)."""
        return self.success_rate >= success_threshold and self.optimality_gap <= gap_threshold

    def to_dict(self) -> dict[str, Any]:
        """The curve point a summary keeps."""
        return {name: getattr(self, name) for name in POINT}
