"""What "converged" means, in one place.

A run is evaluated every ``eval_every_episodes`` training episodes: the greedy policy flies the
fixed evaluation set (>= 200 episodes, :mod:`uavoran.agent.evaluation`). The run **converges**
at the first evaluation where the greedy success rate is >= 95 % **and** the optimality gap
against the exact planner is <= 10 %. Then:

* ``convergence_episode``: training episodes finished at that evaluation;
* ``convergence_time_s``: training wall time to that point (evaluations excluded: they
  measure, they do not train);
* ``convergence_cpu_s``: training CPU seconds to that point (user + system of the training
  process, evaluations excluded): the time the studies compare, which a busy machine does not
  inflate;
* ``energy_wh``: training energy to that point (evaluations excluded too);
* ``episodes_to_95_success``: the first training episode at which the success rate of the
  last 100 training (exploring) episodes reaches 95 % (the paper's "episodes to 95 % success
  rate"); None if never.

A run that never converges reports ``converged: false`` and its totals instead. Because the
10 % gap is strict, ``episodes_to_gap`` also records, for looser gaps (50 %, 25 %, 15 %), the first
evaluation with success >= 95 % and a gap at most that; it compares runs that all miss 10 %.
The first evaluation is at episode 0, before any training: ``initial_success_rate`` and
``initial_optimality_gap`` (for a transfer, the parent model's zero-shot score).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavoran.agent.record import Evaluation

SUCCESS_WINDOW_EPISODES = 100
LOOSER_GAPS = (0.5, 0.25, 0.15)


def episodes_to_success(reached: np.ndarray, rate: float = 0.95) -> int | None:
    """First episode (1-based) where the trailing-100 training success rate reaches ``rate``."""
    reached = np.asarray(reached, dtype=float)
    if len(reached) < SUCCESS_WINDOW_EPISODES:
        return None
    window = (
        np.convolve(reached, np.ones(SUCCESS_WINDOW_EPISODES), "valid") / SUCCESS_WINDOW_EPISODES
    )
    hits = np.flatnonzero(window >= rate)
    return int(hits[0] + SUCCESS_WINDOW_EPISODES) if len(hits) else None


def first_within(
    evaluations: list[Evaluation], success_threshold: float, gap: float
) -> Evaluation | None:
    """The first evaluation with success >= ``success_threshold`` and a gap <= ``gap``."""
    return next((e for e in evaluations if e.converged(success_threshold, gap)), None)


def table_metrics(
    evaluations: list[Evaluation],
    reached: np.ndarray,
    success_threshold: float,
    gap_threshold: float,
) -> dict[str, Any]:
    """The Table I metrics of a run (see the module docstring)."""

    def within(gap: float) -> int | None:
        e = first_within(evaluations, success_threshold, gap)
        return e.episode if e else None

    first = first_within(evaluations, success_threshold, gap_threshold)
    last = evaluations[-1] if evaluations else None
    at = first or last
    return {
        "converged": first is not None,
        "success_threshold": success_threshold,
        "gap_threshold": gap_threshold,
        "convergence_episode": first.episode if first else None,
        "convergence_time_s": first.train_time_s if first else None,
        "convergence_cpu_s": first.train_cpu_s if first else None,
        "episodes_to_95_success": episodes_to_success(reached),
        "energy_wh": at.energy_wh if at else 0.0,
        "episodes_to_gap": {f"{gap:g}": within(gap) for gap in (*LOOSER_GAPS, gap_threshold)},
        "initial_success_rate": evaluations[0].success_rate if evaluations else None,
        "initial_optimality_gap": evaluations[0].optimality_gap if evaluations else None,
    }
