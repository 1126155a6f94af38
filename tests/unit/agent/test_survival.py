"""The studies' statistics: Kaplan-Meier medians with censoring, paired bootstrap CIs, cells."""

import numpy as np

from uavoran.studies.survival import (
    bootstrap_reduction,
    format_ci,
    format_km,
    kaplan_meier,
    km_median,
    km_median_ci,
    km_medians,
    median_ci,
    milestone_events,
)


def test_kaplan_meier_by_hand():
    # 5 runs: events at 100, 200, 300; two censored at the budget 400
    times = np.array([300, 100, 400, 200, 400])
    observed = np.array([True, True, False, True, False])
    steps, survival = kaplan_meier(times, observed)
    np.testing.assert_allclose(steps, [100, 200, 300])
    np.testing.assert_allclose(survival, [4 / 5, 3 / 5, 2 / 5])
    assert km_median(times, observed) == 300


def test_km_median_with_censoring_between_events_by_hand():
    # events at 100, 300, 400; censored at 200 and 500. At risk: 5, then 3 (after the
    # censoring at 200), then 2: S = 4/5, 4/5 * 2/3 = 8/15 > 1/2, 8/15 * 1/2 = 4/15 <= 1/2
    times = np.array([100, 200, 300, 400, 500])
    observed = np.array([True, False, True, True, False])
    _, survival = kaplan_meier(times, observed)
    np.testing.assert_allclose(survival, [4 / 5, 8 / 15, 4 / 15])
    assert km_median(times, observed) == 400
    # neither the median of the runs that got there (300) nor one that counts the censored
    # runs as events (300)
    assert np.median(times[observed]) == 300 and np.median(times) == 300


def test_censored_runs_count_they_are_not_dropped():
    # 2 of 5 converge early: dropping the censored ones would give a median of 150
    times = np.array([100, 200, 1000, 1000, 1000])
    observed = np.array([True, True, False, False, False])
    assert km_median(times, observed) is None
    # a censoring before the event time lowers the risk set, as Kaplan-Meier has it
    _, survival = kaplan_meier(np.array([50, 100, 200]), np.array([False, True, True]))
    np.testing.assert_allclose(survival, [0.5, 0.0])
    assert km_median(np.array([50, 100, 200]), np.array([False, True, True])) == 100


def test_a_survival_of_exactly_one_half_is_the_median_despite_rounding():
    # 10 runs: S = 0.8 at 100, 0.6 at 200, 0.6 * 5/6 = 1/2 at 300 (0.5000000000000001 in floats)
    times = np.array([100, 100, 200, 200, 300, 300, 400, 400, 500, 3000])
    observed = np.array([True] * 5 + [False, True, True, True, False])
    assert km_median(times, observed) == 300


def test_km_medians_of_many_samples_agree_with_the_estimate_of_each():
    rng = np.random.default_rng(3)
    times = rng.choice([100.0, 200, 300, 400, 3000], size=(400, 7))
    observed = (rng.random((400, 7)) < 0.6) & (times < 3000)
    many = km_medians(times, observed)
    for t, o, m in zip(times, observed, many, strict=True):
        steps, survival = kaplan_meier(t, o)
        hit = np.flatnonzero(survival <= 0.5 + 1e-12)
        assert m == (steps[hit[0]] if len(hit) else np.inf)


def test_km_median_ci_brackets_the_median_and_says_where_it_is_open():
    rng = np.random.default_rng(0)
    times = np.array([900.0, 1000, 1100, 1200, 1300, 1400, 1500, 3000])
    observed = times < 3000
    median, low, high = km_median_ci(times, observed, rng)
    assert median == 1200 and low <= median <= high and high < 3000
    # 2 of 5 reached: the median is not, and the CI's upper end lies past the longest run
    median, low, high = km_median_ci(
        np.array([100.0, 200, 3000, 3000, 3000]), np.array([True, True, False, False, False]), rng
    )
    assert median is None and high is None and low == 100


def test_the_paired_bootstrap_ci_contains_the_true_reduction():
    # seeds differ a lot (800-2200 episodes from scratch); transfer takes 60 % of each seed's
    # episodes, give or take 3 %: the true reduction is 40 %
    rng = np.random.default_rng(1)
    scratch = np.array([800.0, 1500, 1000, 2200, 1200, 900, 1800, 1100, 1300, 2000])
    transfer = 0.6 * scratch * rng.uniform(0.97, 1.03, size=len(scratch))
    seen = np.ones(len(scratch), bool)
    point, low, high, kind = bootstrap_reduction((transfer, seen), (scratch, seen), rng)
    assert kind == "=" and abs(point - 0.4) < 0.03 and low <= 0.4 <= high and low > 0.3
    # pairing is what makes it narrow: with the transfers' seeds shuffled it is wider
    shuffled = transfer[rng.permutation(len(transfer))]
    unpaired = bootstrap_reduction((shuffled, seen), (scratch, seen), rng)
    assert unpaired[2] - unpaired[1] > 2 * (high - low)


def test_paired_bootstrap_reduction_and_its_bounds():
    rng = np.random.default_rng(0)
    scratch = (np.array([1000.0, 1200, 900, 1100, 1000, 950]), np.ones(6, bool))
    half = (scratch[0] / 2, np.ones(6, bool))
    point, low, high, kind = bootstrap_reduction(half, scratch, rng, 3000)
    assert kind == "=" and abs(point - 0.5) < 1e-9 and low <= 0.5 <= high
    same = bootstrap_reduction(scratch, scratch, rng, 3000)
    assert same[:3] == (0.0, 0.0, 0.0)
    never = (np.full(6, 3000.0), np.zeros(6, bool))
    bound = bootstrap_reduction(half, never, rng, 3000)
    assert bound[3] == ">=" and abs(bound[0] - (1 - 500 / 3000)) < 1e-9
    assert bootstrap_reduction(never, scratch, rng, 3000)[3] == "<="
    assert bootstrap_reduction(never, never, rng, 3000)[0] is None
    # without a limit a median not reached is its own arm's longest run
    longer = (np.full(6, 6000.0), np.zeros(6, bool))
    assert abs(bootstrap_reduction(half, longer, rng)[0] - (1 - 500 / 6000)) < 1e-9


def test_median_ci_skips_missing_scores():
    rng = np.random.default_rng(0)
    assert median_ci([None, float("inf")], rng) == (None, None, None)
    median, low, high = median_ci([0.1, None, 0.3, 0.2], rng)
    assert median == 0.2 and 0.1 <= low <= median <= high <= 0.3


def test_milestone_events_censor_a_run_at_its_totals():
    def evaluation(episode, gap):
        return {
            "episode": episode,
            "train_time_s": episode / 100,
            "energy_wh": episode / 1e4,
            "success_rate": 1.0,
            "optimality_gap": gap,
        }

    got_there = {"evaluations": [evaluation(0, 0.9), evaluation(100, 0.2), evaluation(200, 0.1)]}
    never = {"evaluations": [evaluation(0, 0.9), evaluation(100, 0.4)]}
    got_there |= {"episodes": 200, "train_time_s": 2.0, "energy_wh": 0.02}
    never |= {"episodes": 150, "train_time_s": 1.7, "energy_wh": 0.015}
    ev = milestone_events([got_there, never], 0.25)
    np.testing.assert_array_equal(ev["observed"], [True, False])
    np.testing.assert_allclose(ev["episodes"], [100, 150])
    np.testing.assert_allclose(ev["time_s"], [1.0, 1.7])
    np.testing.assert_allclose(ev["energy_wh"], [0.01, 0.015])


def test_cells_say_which_figures_are_bounds():
    assert format_km(1200.0, (1000.0, None), 3000.0, 2, 3) == "1200 [1000, >= 3000] (2/3)"
    assert format_km(None, (1000.0, None), 3000.0, 1, 3) == ">= 3000 [1000, >= 3000] (1/3)"
    assert format_km(12.34, (12.34, 12.34), 12.34, 1, 1, 1) == "12.3 (1/1)"
    assert format_ci((0.5, 0.25, 0.75, ">="), 1, pct=True) == ">= 50.0 % [25.0, 75.0]"
    assert format_ci((None, None, None, "n/a")) == "n/a"
