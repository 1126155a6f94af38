"""Paired comparisons of an arm with a reference over the same seeds: per-seed differences of
a censored time to an event, an exact signed-rank test on them, and Holm's correction across
the comparisons of a table.

**Censoring rule.** A run that never got there is given the time at which it stopped (its
budget of episodes, its total CPU seconds); it is never dropped. Every pair then falls in one
of four cases:

* both got there: the difference is exact;
* only the reference did not: its true time is longer, so the difference ``arm - reference``
  is an upper bound (the saving is at least the one shown): conservative for the arm;
* only the arm did not: its true time is longer, so the difference could be larger still: the
  pair is ranked as the arm's largest loss (above every other pair), conservative again;
* neither did: a tie (difference 0), which counts in the ranks and for neither side.

**Test.** The Wilcoxon signed-rank statistic (the sum of the ranks of ``|d|``, average ranks
for ties, signed) against its exact null distribution, every one of the ``2^n`` sign flips
enumerated (a seeded Monte-Carlo sample of them past :data:`EXACT_UP_TO` pairs); two-sided.
With 10 pairs the smallest p-value is 2 / 1024 = 0.002.

**Multiplicity.** Holm's step-down adjustment over every comparison of a table (cities x
metrics), so a claim "p < 0.05" holds for the whole table at once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.stats import rankdata

EXACT_UP_TO = 16
"""Pairs up to which every sign flip is enumerated (``2^16`` = 65,536)."""
MONTE_CARLO_FLIPS = 100_000
"""Sign flips sampled past :data:`EXACT_UP_TO` pairs."""


@dataclass(frozen=True)
class PairedComparison:
    """An arm against the reference over paired seeds, on one time to an event.

    Attributes:
        pairs: seeds compared.
        both_reached: pairs where both runs got there (exact differences).
        reference_censored: pairs where only the reference did not (upper bounds).
        arm_censored: pairs where only the arm did not (ranked as its largest losses).
        neither: pairs where neither did (ties).
        median_difference: the median over the seeds of ``arm - reference``, a run that did
            not get there at the time it stopped.
        median_ratio: the median over the seeds of ``arm / reference`` (the same rule; 1 for a
            pair where neither got there).
        ratio_kind: ``"="`` (no run censored), ``"<="`` (only references censored: the true
            median ratio is at most this) or ``"~"`` (an arm or both censored somewhere:
            neither bound).
        p_value: the two-sided exact signed-rank p-value.
        p_holm: ``p_value`` after Holm's adjustment over the table (set by :func:`holm`).
    """

    pairs: int
    both_reached: int
    reference_censored: int
    arm_censored: int
    neither: int
    median_difference: float
    median_ratio: float | None
    ratio_kind: str
    p_value: float
    p_holm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def signed_rank_p(differences: np.ndarray, rng: np.random.Generator | None = None) -> float:
    """Two-sided p-value of the signed-rank statistic of ``differences`` under the null that
    each one's sign is a fair coin (exact up to :data:`EXACT_UP_TO` of them; zeros count in
    the ranks and add nothing to the statistic)."""
    d = np.asarray(differences, dtype=float)
    if len(d) == 0 or not np.any(d):
        return 1.0
    ranks = rankdata(np.abs(d)) * (d != 0)
    observed = abs(float(np.sum(np.sign(d) * ranks)))
    n = len(d)
    if n <= EXACT_UP_TO:
        codes = np.arange(2**n, dtype=np.int64)[:, None]
        signs = ((codes >> np.arange(n)) & 1) * 2 - 1
    else:
        rng = rng or np.random.default_rng(0)
        signs = rng.choice([-1, 1], size=(MONTE_CARLO_FLIPS, n))
    stats = np.abs(signs @ ranks)
    return float(np.mean(stats >= observed - 1e-9))


def compare(
    arm: tuple[np.ndarray, np.ndarray], reference: tuple[np.ndarray, np.ndarray]
) -> PairedComparison:
    """``arm`` against ``reference``, each ``(times, observed)`` with the seeds in the same
    order (a run not observed at the time it stopped): the module's rule and test."""
    t_arm, o_arm = (np.asarray(a) for a in arm)
    t_ref, o_ref = (np.asarray(a) for a in reference)
    if t_arm.shape != t_ref.shape:
        raise ValueError(f"unpaired arms: {len(t_arm)} runs against {len(t_ref)}")
    o_arm, o_ref = o_arm.astype(bool), o_ref.astype(bool)
    t_arm, t_ref = t_arm.astype(float), t_ref.astype(float)
    d = t_arm - t_ref
    neither = ~o_arm & ~o_ref
    arm_only = ~o_arm & o_ref
    d[neither] = 0.0
    ranked = d.copy()
    if arm_only.any():
        top = float(np.max(np.abs(d), initial=0.0)) + 1.0
        ranked[arm_only] = top  # above every other pair's loss
    ratio = np.divide(t_arm, t_ref, out=np.full_like(t_arm, np.nan), where=t_ref > 0)
    ratio[neither] = 1.0  # a tie
    kind = "=" if (o_arm & o_ref).all() else "<=" if not (~o_arm).any() else "~"
    finite = ratio[np.isfinite(ratio)]
    return PairedComparison(
        pairs=len(d),
        both_reached=int((o_arm & o_ref).sum()),
        reference_censored=int((o_arm & ~o_ref).sum()),
        arm_censored=int(arm_only.sum()),
        neither=int(neither.sum()),
        median_difference=float(np.median(d)) + 0.0 if len(d) else 0.0,
        median_ratio=float(np.median(finite)) if len(finite) else None,
        ratio_kind=kind,
        p_value=signed_rank_p(ranked),
    )


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given."""
    p = np.asarray(p_values, dtype=float)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adjusted = np.empty(m)
    running = 0.0
    for i, k in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[k]))
        adjusted[k] = running
    return adjusted.tolist()
