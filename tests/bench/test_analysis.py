"""Seed-level uncertainty: the hierarchical bootstrap, the seed-stratified test and Holm's adjustment,
each against a hand computation."""

from collections import Counter

import numpy as np
import pytest
from scipy.stats import chi2

from lerobot_focal.bench.analysis import (
    _resampled_rate,
    difference_interval,
    hierarchical_bootstrap,
    holm,
    seed_mean_rate,
    stratified_test,
)

# Two seeds: one succeeds in both of its episodes, the other in one of two.
SMALL = [[1, 1], [0, 1]]
# The exact two-stage bootstrap distribution of SMALL's rate, by hand: draw 2 seeds with replacement
# (AA, AB, BA, BB, 1/4 each), then 2 episodes of each drawn seed (A's rate is always 1; B's is 0, 0.5, 1
# with probability 1/4, 1/2, 1/4). E.g. P(rate = 0) = P(BB) * P(B -> 0)^2 = 1/4 * 1/16.
EXACT = {0.0: 1 / 64, 0.25: 1 / 16, 0.5: 7 / 32, 0.75: 5 / 16, 1.0: 25 / 64}


def test_the_rate_is_the_mean_over_seeds_not_over_pooled_episodes():
    assert sum(EXACT.values()) == pytest.approx(1.0)
    assert seed_mean_rate([[1, 1, 1, 1], [0, 1]]) == pytest.approx(0.75)  # pooled episodes would give 5/6


def test_the_hierarchical_bootstrap_draws_the_hand_computed_distribution():
    rng = np.random.default_rng(0)
    draws = Counter(_resampled_rate(SMALL, rng) for _ in range(40_000))
    for value, probability in EXACT.items():
        assert draws[value] / 40_000 == pytest.approx(probability, abs=0.01)
    # Percentiles of that distribution: 2.5% falls in the 0.25 step (cumulative 0.016 -> 0.078), 97.5% at 1.
    assert hierarchical_bootstrap(SMALL, draws=20_000) == (0.75, 0.25, 1.0)


def test_a_difference_of_equal_policies_is_zero_with_an_interval_around_it():
    seeds = [[1, 0, 1, 1, 0], [0, 0, 1, 0, 1], [1, 1, 1, 0, 1]]
    diff, low, high = difference_interval(seeds, seeds, draws=4000)
    assert diff == 0 and low < 0 < high
    diff, low, high = difference_interval([[1] * 10] * 3, [[0] * 10] * 3, draws=500)
    assert (diff, low, high) == (100.0, 100.0, 100.0)


def test_the_stratified_test_is_cochran_mantel_haenszel_by_hand():
    a = [[1] * 8 + [0] * 2, [1] * 6 + [0] * 4]  # seed i of policy a: 8/10, 6/10
    b = [[1] * 4 + [0] * 6, [1] * 3 + [0] * 7]  # seed i of policy b: 4/10, 3/10
    # Per stratum (a's successes x, b's successes y, 10 episodes each): E[x] = (x + y) / 2 and
    # Var[x] = 10 * 10 * (x + y) * (20 - x - y) / (20^2 * 19); statistic with continuity correction 0.5.
    expected, variance, observed = 0.0, 0.0, 0.0
    for x, y in ((8, 4), (6, 3)):
        observed += x
        expected += (x + y) / 2
        variance += 100 * (x + y) * (20 - x - y) / (400 * 19)
    statistic = (abs(observed - expected) - 0.5) ** 2 / variance
    assert stratified_test(a, b) == pytest.approx(chi2.sf(statistic, 1))
    assert stratified_test([[1, 1], [1]], [[1], [1, 1]]) == 1.0  # all successes: nothing to tell
    with pytest.raises(ValueError, match="pairs seeds"):
        stratified_test(a, b[:1])


def test_holm_by_hand():
    # Sorted 0.01, 0.03, 0.04 -> x3, x2, x1 = 0.03, 0.06, 0.04 -> running maximum 0.03, 0.06, 0.06.
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5]) == [0.5] and holm([]) == []


def test_outcomes_must_be_episodes_of_seeds():
    with pytest.raises(ValueError, match="0/1"):
        seed_mean_rate([[1, 2]])
    with pytest.raises(ValueError, match="at least one seed"):
        hierarchical_bootstrap([])
