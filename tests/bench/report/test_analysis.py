"""Seed-level uncertainty: the hierarchical bootstrap, the paired t over seeds, the seed-stratified CMH
test, Holm's adjustment, the four verdicts and the power simulation, each against a hand computation."""

from collections import Counter

import numpy as np
import pytest
from scipy.stats import chi2

from lerobot_focal.bench.report.analyse.protocol import (
    CANNOT_TELL,
    DIFFERENT,
    DIRECTION_REPRODUCED,
    OPPOSITE,
    SIZE_REPRODUCED,
    _resampled_rates,
    between_seed_sd,
    comparison_verdict,
    detectable_difference,
    difference_interval,
    hierarchical_bootstrap,
    holm,
    seed_level_test,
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
    draws = Counter(_resampled_rates(SMALL, rng, 40_000).tolist())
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


def _rewards(per_label: dict[str, list[int]], scene="normal"):
    """(label, task, scene) -> max rewards, from per-label transfer outcomes (4: transferred, 2: lifted)."""
    return {
        (label, "AlohaTransferCube-v0", scene): [4 if o else 2 for o in outcomes]
        for label, outcomes in per_label.items()
    }


def test_registered_comparisons_pair_seeds_adjust_by_holm_and_give_verdicts():
    from dataclasses import replace

    from lerobot_focal.bench.presets import CPU
    from lerobot_focal.bench.report.analyse.protocol import (
        protocol_cells,
        registered_comparisons,
        seed_level_test,
    )

    task = "AlohaTransferCube-v0"
    focal = {
        "focal_cvae": [1] * 9 + [0],
        "focal_cvae~seed2000": [1] * 8 + [0] * 2,
        "focal_cvae~seed3000": [1] * 10,
    }
    act = {"act_trainable_norm": [1] * 2 + [0] * 8, "act_trainable_norm~seed2000": [0] * 10}
    rewards = _rewards({**focal, **act})
    entries = registered_comparisons(CPU, rewards, task, draws=2000)
    by_row = {e["row"]: e for e in entries}
    table2 = by_row["Table 2, cube"]
    # Only the seeds both sides have are paired (seed 3000 has no ACT run yet).
    assert table2["seeds"] == [1000, 2000] and table2["phase"] == "transferred"
    assert table2["policy_rate"]["percent"] == pytest.approx(85.0)
    assert table2["rival_rate"]["percent"] == pytest.approx(10.0)
    a, b = (
        [focal["focal_cvae"], focal["focal_cvae~seed2000"]],
        [act["act_trainable_norm"], act["act_trainable_norm~seed2000"]],
    )
    # Primary: the seed-level paired t (differences 70 and 80 points); secondary: CMH over episodes.
    expected = seed_level_test(a, b)
    assert table2["difference"] == pytest.approx([75.0, expected.low, expected.high])
    assert table2["p"] == pytest.approx(expected.p) and table2["test"] == "paired t over training seeds"
    assert table2["p_cmh"] == pytest.approx(stratified_test(a, b))
    assert table2["difference_episodes"][0] == pytest.approx(75.0)
    # One comparison has data, so Holm leaves its p as it is; the others are pending. 75 points over two
    # seeds is p = 0.042: the paper's +8 lies far outside the interval, so the direction only.
    assert table2["holm_p"] == pytest.approx(table2["p"]) and table2["p"] < 0.05
    assert table2["verdict"] == DIRECTION_REPRODUCED
    assert table2["complete"] is False  # 2 of the preset's 3 seeds: an interim verdict
    assert [e["status"] for e in entries] == ["tested", "pending", "pending", "pending"]
    # With a second tested comparison, Holm adjusts both, each family (paired t, CMH) on its own.
    second = _rewards(
        {
            "focal_cvae@background_color": [1] * 5 + [0] * 5,
            "act_trainable_norm@background_color": [1] * 4 + [0] * 6,
        },
        "background_color",
    )
    both = [
        e
        for e in registered_comparisons(CPU, {**rewards, **second}, task, draws=500)
        if e["status"] == "tested"
    ]
    assert [e["holm_p_cmh"] for e in both] == pytest.approx(holm([e["p_cmh"] for e in both]))
    # One seed in background_color: no seed-level test at all, so no verdict and no Holm step for it.
    assert both[1]["p"] is None and "1 paired seed(s)" in both[1]["untestable"]
    assert both[1]["verdict"] == CANNOT_TELL and both[0]["holm_p"] == pytest.approx(both[0]["p"])
    cells = {(c["contender"], c["scene"]): c for c in protocol_cells(replace(CPU), rewards, task, draws=500)}
    assert cells[("focal_cvae", "normal")]["phases"]["lifted"]["percent"] == 100.0  # every episode lifted
    assert cells[("focal_cvae", "normal")]["phases"]["transferred"]["per_seed_percent"] == [90.0, 80.0, 100.0]
    assert (
        cells[("focal_cvae", "normal")]["primary"]
        and not cells[("act_trainable_norm", "normal")]["reference"]
    )


def test_the_seed_level_test_is_a_paired_t_over_per_seed_rates_by_hand():
    from scipy.stats import t

    # Campaign 1's Table 2 per-seed rates (focal_cvae 20/30, 12/30, 22/30; ACT 26/30, 21/30, 24/30).
    a = [[1] * k + [0] * (30 - k) for k in (20, 12, 22)]
    b = [[1] * k + [0] * (30 - k) for k in (26, 21, 24)]
    diffs = np.array([-20.0, -30.0, -20 / 3])
    se = diffs.std(ddof=1) / np.sqrt(3)
    result = seed_level_test(a, b)
    assert result.difference == pytest.approx(diffs.mean())
    assert result.p == pytest.approx(2 * t.sf(abs(diffs.mean() / se), 2))
    assert (result.low, result.high) == pytest.approx(
        (diffs.mean() - t.ppf(0.975, 2) * se, diffs.mean() + t.ppf(0.975, 2) * se)
    )
    # The review's numbers: p 0.108, interval [-48.0, +10.2], which holds the paper's +8.
    assert result.p == pytest.approx(0.108, abs=0.001)
    assert (round(result.low, 1), round(result.high, 1)) == (-48.0, 10.2)
    # Seeds are the replicates: the episode-level CMH calls the same data significant.
    assert stratified_test(a, b) < 0.01


@pytest.mark.parametrize(
    ("a", "b", "reason"),
    [
        ([[0, 0]] * 3, [[0, 0]] * 3, "episode(s) in a seed"),  # 0 / 2 against 0 / 2: the smoke report
        ([[0] * 10] * 3, [[0] * 10] * 3, "no variance"),
        ([[1] * 10, [0] * 10], [[0] * 10, [0] * 10][:2], None),
        ([[1] * 10], [[0] * 10], "paired seed(s)"),
    ],
)
def test_degenerate_cells_have_no_seed_level_p(a, b, reason):
    result = seed_level_test(a, b)
    if reason is None:
        assert result.p is not None
    else:
        assert result.p is None and result.low is None and reason in result.reason
        assert (
            comparison_verdict([result.difference, result.low, result.high], result.p, (94, 86))
            == CANNOT_TELL
        )


def test_the_four_verdicts_one_definition_each():
    paper = (94, 86)  # +8
    assert comparison_verdict((10.0, 2.0, 18.0), 0.01, paper) == SIZE_REPRODUCED  # significant, +8 inside
    assert (
        comparison_verdict((40.0, 30.0, 50.0), 0.01, paper) == DIRECTION_REPRODUCED
    )  # significant, +8 outside
    assert comparison_verdict((-30.0, -50.0, -10.0), 0.01, paper) == OPPOSITE
    assert comparison_verdict((5.0, -5.0, 15.0), 0.30, paper) == CANNOT_TELL
    assert comparison_verdict((0.0, -5.0, 4.0), 0.9, (90, 72)) == CANNOT_TELL  # not significant: no verdict
    assert comparison_verdict((5.0, 1.0, 9.0), 0.01, None) == DIFFERENT
    assert comparison_verdict((5.0, None, None), None, paper) == CANNOT_TELL
    # Campaign 1's Table 6 (+64 [+50, +78] against the paper's +18): the direction, not the size.
    assert comparison_verdict((64.4, 50.0, 77.8), 0.001, (90, 72)) == DIRECTION_REPRODUCED


def test_the_detectable_difference_shrinks_with_seeds_and_grows_with_the_spread():
    kwargs = {"alpha": 0.05, "sims": 1000}
    few, many = (detectable_difference(n, 20, seed_sd_points=12.0, **kwargs) for n in (4, 12))
    assert few is not None and many is not None and many < few
    calm = detectable_difference(12, 20, seed_sd_points=2.0, **kwargs)
    assert calm < many
    # Below the test's minimum design nothing is detectable.
    assert detectable_difference(1, 20, seed_sd_points=12.0, **kwargs) is None
    # Rough check against the normal approximation: 12 paired seeds, per-seed rate SD sqrt(12^2 + binomial)
    # on each side, so the difference has SD ~ sqrt(2 * (144 + 0.21 * 10^4 / 20)) ~ 22 points; 80% power at
    # 0.05 two-sided with t(11) needs ~ (2.20 + 0.88) * 22 / sqrt(12) ~ 20 points.
    assert 15 <= many <= 25


def test_between_seed_sd_removes_the_episode_noise():
    cells = [{"phases": {"x": {"per_seed_percent": [50.0, 50.0, 50.0], "episodes_per_seed": [30] * 3}}}]
    assert between_seed_sd(cells, "x") == 0.0  # identical seeds: no spread beyond the episodes'
    spread = [{"phases": {"x": {"per_seed_percent": [20.0, 50.0, 80.0], "episodes_per_seed": [1000] * 3}}}]
    assert between_seed_sd(spread, "x") == pytest.approx(30.0, abs=0.5)
    assert between_seed_sd(spread, "y") is None
