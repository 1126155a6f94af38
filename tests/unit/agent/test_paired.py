"""Paired comparisons: the exact signed-rank test against known answers, the censoring rule,
Holm's adjustment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import wilcoxon

from uavoran.studies.paired import compare, holm, signed_rank_p


def test_ten_pairs_all_one_way_give_the_smallest_exact_p() -> None:
    assert signed_rank_p(-np.arange(1, 11.0)) == pytest.approx(2 / 1024)


def test_the_exact_p_matches_scipys_exact_wilcoxon_without_ties() -> None:
    d = np.array([-3.1, 1.2, -4.5, -0.7, 2.2, -5.9, -6.3, 0.4, -8.8])
    expected = wilcoxon(d, method="exact").pvalue
    assert signed_rank_p(d) == pytest.approx(expected)


def test_no_difference_is_no_evidence() -> None:
    assert signed_rank_p(np.zeros(10)) == 1.0
    assert signed_rank_p(np.array([1.0, -1.0, 2.0, -2.0])) == 1.0


def test_a_censored_reference_is_an_upper_bound_on_the_difference() -> None:
    arm = (np.array([50.0, 60, 70]), np.array([True, True, True]))
    scratch = (np.array([480.0, 480, 300]), np.array([False, False, True]))
    c = compare(arm, scratch)
    assert (c.both_reached, c.reference_censored, c.arm_censored, c.neither) == (1, 2, 0, 0)
    assert c.median_difference == pytest.approx(-420.0)
    assert c.ratio_kind == "<="
    assert c.median_ratio == pytest.approx(60 / 480)


def test_an_arm_censored_is_ranked_as_its_largest_loss() -> None:
    # the arm is cheaper per episode: censored, it stopped at fewer CPU seconds than the
    # reference took to get there; the rule must not count that pair as a win
    arm = (np.array([10.0, 11, 12, 13, 14, 15, 16, 17, 18, 5]), np.ones(10, bool))
    arm[1][-1] = False
    scratch = (np.full(10, 100.0), np.ones(10, bool))
    c = compare(arm, scratch)
    assert c.arm_censored == 1 and c.ratio_kind == "~"
    flipped = np.array([-90.0, -89, -88, -87, -86, -85, -84, -83, -82, 91])
    assert c.p_value == pytest.approx(signed_rank_p(flipped))
    assert c.p_value > signed_rank_p(-np.arange(1, 11.0))


def test_pairs_where_neither_got_there_are_ties() -> None:
    never = (np.full(4, 480.0), np.zeros(4, bool))
    c = compare(never, never)
    assert c.neither == 4 and c.median_difference == 0.0 and c.p_value == 1.0


def test_unpaired_arms_are_refused() -> None:
    with pytest.raises(ValueError, match="unpaired"):
        compare((np.ones(3), np.ones(3, bool)), (np.ones(2), np.ones(2, bool)))


def test_holm_steps_down_and_stays_monotone() -> None:
    assert holm([0.01, 0.04, 0.03, 0.5]) == pytest.approx([0.04, 0.09, 0.09, 0.5])
    assert holm([0.002] * 8) == pytest.approx([0.016] * 8)
