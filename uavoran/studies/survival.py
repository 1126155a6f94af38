"""Time to a milestone over paired training runs: Kaplan-Meier medians with censoring, paired
bootstrap CIs of reductions, and how both are written in a table.

Both studies report this way: ``uavoran experiment transfer`` (:mod:`uavoran.studies.study`)
and ``uavoran experiment paper`` (:mod:`uavoran.studies.experiment`).

A run's *event* is the first evaluation at which it reached a milestone (greedy success >=
95 % and a gap <= some threshold): the episodes, training time and energy it had spent by
then. A run that never got there is **censored** where it stopped (at its budget, its totals):
it stays in the risk set up to then and is never dropped, so two arms of a comparison always
cover the same seeds. The figure is the Kaplan-Meier median; where fewer than half the runs got
there the median is not reached and lies past the longest run, written ``>= X``.

A reduction ``1 - median(arm) / median(scratch)`` comes with a 95 % paired bootstrap CI: the
seeds are resampled, the same ones in both arms.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from uavoran.agent.convergence import first_within
from uavoran.agent.record import Evaluation

BOOTSTRAP_RESAMPLES = 2000
"""Resamples of every bootstrap CI."""
_HALF = 0.5 + 1e-12
"""Survival at or below one half (with room for rounding: 5/6 * 4/5 * 3/4 is 0.5)."""

Reduction = tuple[float | None, float | None, float | None, str]
"""``(point, low, high, kind)``: see :func:`bootstrap_reduction`."""


def kaplan_meier(times: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan-Meier estimate of P(not there yet): the event times and the survival just
    after each. A run censored at a time counts as at risk at that time (censored after the
    events tied with it), then leaves the risk set."""
    times = np.asarray(times, dtype=float)
    observed = np.asarray(observed, dtype=bool)
    unique, inverse = np.unique(times, return_inverse=True)
    leaving = np.bincount(inverse, minlength=len(unique))
    events = np.bincount(inverse, weights=observed, minlength=len(unique))
    at_risk = len(times) - np.concatenate([[0], np.cumsum(leaving)[:-1]])
    survival = np.cumprod(1.0 - events / at_risk)
    keep = events > 0
    return unique[keep], survival[keep]


def km_medians(times: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """The Kaplan-Meier median of each row of ``times`` and ``observed`` (shape ``(B, n)``,
    ``B`` samples of ``n`` runs), ``inf`` where it is not reached: the first event time at
    which the survival is <= 1/2.

    In each row the runs are taken in time order, the events before the censorings tied with
    them, and the ``i``-th (``n - i`` still at risk) multiplies the survival by ``1 - 1 / (n -
    i)`` if it is an event. Over ``d`` tied events that is ``(r - d) / r``, the Kaplan-Meier
    step, so the first run at which the product is <= 1/2 is the median's."""
    times = np.atleast_2d(np.asarray(times, dtype=float))
    observed = np.atleast_2d(np.asarray(observed, dtype=bool))
    n = times.shape[1]
    if n == 0:
        return np.full(len(times), np.inf)
    order = np.argsort(~observed, axis=1, kind="stable")
    order = np.take_along_axis(
        order, np.argsort(np.take_along_axis(times, order, 1), 1, kind="stable"), 1
    )
    t = np.take_along_axis(times, order, 1)
    seen = np.take_along_axis(observed, order, 1)
    survival = np.cumprod(1.0 - seen / (n - np.arange(n)), axis=1)
    hit = survival <= _HALF
    first = hit.argmax(axis=1)
    return np.where(hit.any(axis=1), t[np.arange(len(t)), first], np.inf)


def km_median(times: np.ndarray, observed: np.ndarray) -> float | None:
    """The Kaplan-Meier median: the first event time at which the survival is <= 1/2, or None
    where fewer than half the runs got there before they were censored."""
    m = float(km_medians(np.asarray(times)[None], np.asarray(observed)[None])[0])
    return m if np.isfinite(m) else None


def _resamples(n: int, rng: np.random.Generator) -> np.ndarray:
    """:data:`BOOTSTRAP_RESAMPLES` rows of ``n`` indices drawn with replacement."""
    return rng.integers(n, size=(BOOTSTRAP_RESAMPLES, n))


def km_median_ci(
    times: np.ndarray, observed: np.ndarray, rng: np.random.Generator
) -> tuple[float | None, float | None, float | None]:
    """The Kaplan-Meier median and its 95 % bootstrap CI (runs resampled). A CI end is None
    where it lies past the longest run (that share of the resamples never reached a median).
    The ends are resampled medians themselves (the outer ones), never interpolated."""
    times = np.asarray(times, dtype=float)
    observed = np.asarray(observed, dtype=bool)
    if len(times) == 0:
        return None, None, None
    idx = _resamples(len(times), rng)
    draws = km_medians(times[idx], observed[idx])
    low = float(np.quantile(draws, 0.025, method="lower"))
    high = float(np.quantile(draws, 0.975, method="higher"))
    return (
        km_median(times, observed),
        low if np.isfinite(low) else None,
        high if np.isfinite(high) else None,
    )


def bootstrap_reduction(
    arm: tuple[np.ndarray, np.ndarray],
    scratch: tuple[np.ndarray, np.ndarray],
    rng: np.random.Generator,
    limit: float | None = None,
) -> Reduction:
    """``1 - median(arm) / median(scratch)`` of Kaplan-Meier medians (each a pair ``(times,
    observed)``, seed ``k`` at index ``k`` in both), its 95 % paired bootstrap CI (the same
    seeds resampled in both arms), and what it is: ``"="``, or ``">="`` where only
    ``scratch``'s median is not reached (the figure is then a lower bound), ``"<="`` where only
    the arm's is (an upper bound); ``(None, None, None, "n/a")`` where neither is.

    A median not reached is taken as ``limit``, or by default as the longest run of its own arm
    (in the resample too): the median lies past it, so the bound holds."""
    a_times, a_seen = (np.asarray(x) for x in arm)
    s_times, s_seen = (np.asarray(x) for x in scratch)
    a = km_median(a_times, a_seen)
    s = km_median(s_times, s_seen)
    if a is None and s is None:
        return None, None, None, "n/a"
    kind = "=" if a is not None and s is not None else (">=" if a is not None else "<=")

    def medians(times: np.ndarray, seen: np.ndarray) -> np.ndarray:
        m = km_medians(times, seen)
        bound = times.max(axis=1) if limit is None else np.full(len(m), float(limit))
        return np.where(np.isfinite(m), m, bound)

    def reductions(idx: np.ndarray) -> np.ndarray:
        return 1.0 - medians(a_times[idx], a_seen[idx]) / medians(s_times[idx], s_seen[idx])

    n = len(a_times)
    draws = reductions(_resamples(n, rng))
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(reductions(np.arange(n)[None])[0]), float(low), float(high), kind


def median_ci(
    values: Sequence[float | None], rng: np.random.Generator
) -> tuple[float | None, float | None, float | None]:
    """The median of the finite values and its 95 % bootstrap CI (None where there are none)."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return None, None, None
    draws = np.median(v[_resamples(len(v), rng)], axis=1)
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(np.median(v)), float(low), float(high)


def milestone_events(runs: Sequence[dict[str, Any]], gap: float) -> dict[str, np.ndarray]:
    """Per run summary (``evaluations``, totals ``episodes``, ``train_time_s``, ``energy_wh``):
    the episodes, training time and energy to its first evaluation with success >= its
    ``success_threshold`` (95 %) and a gap <= ``gap``, or its totals where it never got there
    (censored); ``observed`` says which."""
    out: dict[str, list[Any]] = {"episodes": [], "time_s": [], "energy_wh": [], "observed": []}
    for run in runs:
        evaluations = [Evaluation(**e) for e in run["evaluations"]]
        first = first_within(evaluations, run.get("success_threshold", 0.95), gap)
        out["episodes"].append(first.episode if first else run["episodes"])
        out["time_s"].append(first.train_time_s if first else run["train_time_s"])
        out["energy_wh"].append(first.energy_wh if first else run["energy_wh"])
        out["observed"].append(first is not None)
    return {k: np.array(v, dtype=bool if k == "observed" else float) for k, v in out.items()}


# ----------------------------------------------------------------------------- formatting
def format_number(x: float | None, digits: int) -> str:
    """``x`` to ``digits`` decimals; ``n/a`` for None."""
    return "n/a" if x is None else f"{x:.{digits}f}"


def format_ci(triple: Sequence[Any], digits: int = 3, pct: bool = False) -> str:
    """``point [low, high]`` of a median or a :data:`Reduction`, with ``>= ``/``<= `` before a
    reduction that is a bound; ``pct``: as a percentage."""
    point, low, high = triple[:3]
    kind = triple[3] if len(triple) > 3 else "="
    if point is None:
        return "n/a"
    scale, unit = (100.0, " %") if pct else (1.0, "")
    text = ("" if kind == "=" else f"{kind} ") + f"{point * scale:.{digits}f}{unit}"
    if low is None or high is None:
        return text
    return text + f" [{low * scale:.{digits}f}, {high * scale:.{digits}f}]"


def format_km(
    median: float | None,
    ci: Sequence[float | None] | None,
    bound: float,
    reached: int,
    runs: int,
    digits: int = 0,
) -> str:
    """A Kaplan-Meier median as a table cell: ``median [low, high] (reached/runs)``; ``>= X``
    for the median or a CI end that is not reached, ``X`` being ``bound``, the longest run."""

    def one(x: float | None) -> str:
        return f">= {bound:.{digits}f}" if x is None else f"{x:.{digits}f}"

    text = one(median)
    if ci is not None and runs > 1:
        text += f" [{one(ci[0])}, {one(ci[1])}]"
    return text + f" ({reached}/{runs})"
