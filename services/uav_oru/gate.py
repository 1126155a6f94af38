"""The promotion gate of a mission's fine-tune: which of the parent and the fine-tune flies,
and whether the fine-tune becomes the latest model of its scenario.

Both are scored on the same evaluation set of the mission's scenario (the run's greedy
evaluations, :mod:`uavoran.agent.evaluation`): the parent by the run's episode-0 evaluation
(its zero-shot score), the fine-tune by the evaluation of the model the run made (a flat
model's training keeps its best snapshot, ``metrics.success_rate`` and
``metrics.optimality_gap``; a planning model's fine-tune is scored by its last evaluation);
the gap is the mean over the evaluation episodes, a failed one charged its optimal
cost-to-go from where it stopped, see :mod:`uavoran.agent.evaluation`.

* **The fine-tune flies** iff it reached the target in at least one evaluation episode, its
  success rate is at least the parent's zero-shot one and its optimality gap at most the
  parent's zero-shot one. Otherwise the parent flies.
* **The fine-tune is promoted** (served as the latest of its scenario) iff it flies and, when
  its budget was at least :data:`CONVERGENCE_GATE_EPISODES` episodes, it also passes the
  convergence test (success >= ``success_threshold`` and gap <= ``gap_threshold`` of its
  training config, 0.95 and 0.10 by default). Shorter budgets are judged against the
  parent only: a fine-tune of a few hundred episodes rarely converges (BENCHMARKS.md), and
  one that beats its parent is the best model there is for that city.
* A fine-tune that is not promoted is still stored, with its parent as its lineage, marked
  ``withheld``: the SDL never answers it as the latest of its scenario and the xApp never
  makes it the latest; only a request naming its id gets it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from uavoran.agent.config import RunConfig, TrainConfig
from uavoran.agent.trainer import TrainResult

CONVERGENCE_GATE_EPISODES: int = RunConfig.max_episodes  # the field's default
"""Fine-tune budgets from which promotion also needs the convergence test [episodes]: the
library's default training budget (``RunConfig.max_episodes``, 6,000), the budget a
training from scratch gets."""


@dataclass(frozen=True)
class GateVerdict:
    """What the gate decided, and the scores it compared."""

    flies_finetune: bool
    promoted: bool
    convergence_required: bool
    converged: bool
    parent_success_rate: float
    parent_optimality_gap: float
    success_rate: float
    optimality_gap: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (an infinite gap as None), as stored in the model's metrics."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in dataclasses.asdict(self).items()
        }


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %" if math.isfinite(x) else "none (no episode reached)"


def promotion_gate(result: TrainResult, config: TrainConfig) -> GateVerdict:
    """The verdict on the fine-tune ``result`` of a run with ``config`` (see the module)."""
    zero_shot = result.evaluations[0]
    return gate_verdict(
        (float(zero_shot.success_rate), float(zero_shot.optimality_gap)),
        (float(result.metrics.success_rate), float(result.metrics.optimality_gap)),
        config.run,
    )


def gate_verdict(
    parent: tuple[float, float], finetune: tuple[float, float], run: RunConfig
) -> GateVerdict:
    """The verdict on a fine-tune scoring ``finetune`` ``(success rate, gap)`` whose parent
    scored ``parent`` on the same evaluation set, with the budget and convergence thresholds
    of ``run`` (see the module)."""
    (s0, g0), (s, g) = parent, finetune
    flies = s > 0 and s >= s0 and g <= g0
    required = run.max_episodes >= CONVERGENCE_GATE_EPISODES
    converged = s >= run.success_threshold and g <= run.gap_threshold
    promoted = flies and (converged or not required)
    scores = f"success {_pct(s)} vs the parent's zero-shot {_pct(s0)}, gap {_pct(g)} vs {_pct(g0)}"
    if not flies:
        reasons = []
        if s <= 0:
            reasons.append("it reached no evaluation episode")
        if s < s0:
            reasons.append("its success is below the parent's")
        if g > g0:
            reasons.append("its gap is above the parent's")
        detail = f"withheld, the parent flies: {'; '.join(reasons)} ({scores})"
    elif not promoted:
        detail = (
            f"withheld, the fine-tune flies: it beats the parent ({scores}) but a budget of "
            f"{run.max_episodes} episodes (>= {CONVERGENCE_GATE_EPISODES}) must converge "
            f"(success >= {_pct(run.success_threshold)}, gap <= {_pct(run.gap_threshold)})"
        )
    else:
        tested = (
            "converged"
            if required
            else f"convergence not required below {CONVERGENCE_GATE_EPISODES} episodes"
        )
        detail = f"promoted: {scores}; {tested}"
    return GateVerdict(flies, promoted, required, converged, s0, g0, s, g, detail)
