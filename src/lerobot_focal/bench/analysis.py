"""Uncertainty that respects how rollouts are nested: episodes within checkpoints within training seeds.

The replicate of a policy is a training run (a seed), not an episode: two trainings of one configuration
differ by tens of points. So a success rate is the mean over seeds of each seed's rate, its interval comes
from a hierarchical bootstrap (resample seeds, then episodes within each drawn seed), and a comparison of
two policies is stratified by seed: the Cochran-Mantel-Haenszel test (statsmodels), with the i-th seed of
each policy forming stratum i, next to the difference in points with its hierarchical-bootstrap interval.
The pre-registered comparisons of a preset are Holm-adjusted together (statsmodels' `multipletests`).

Input everywhere: per seed, the 0/1 outcomes of its episodes (all checkpoints of that seed pooled), e.g.
[[1, 0, 1, ...], [0, 0, 1, ...], ...].
"""

from collections.abc import Sequence

import numpy as np

Outcomes = Sequence[Sequence[int]]  # per seed, its episodes' 0/1 outcomes


def seed_mean_rate(outcomes: Outcomes) -> float:
    """The policy's success rate: the mean over seeds of each seed's rate."""
    _check(outcomes, "outcomes")
    return float(np.mean([np.mean(seed) for seed in outcomes]))


def hierarchical_bootstrap(
    outcomes: Outcomes, *, draws: int = 10_000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """(rate, low, high): the seed-mean rate and its percentile interval from `draws` two-stage resamples
    (seeds with replacement, then each drawn seed's episodes with replacement)."""
    return _interval(
        lambda rng: _resampled_rate(outcomes, rng), seed_mean_rate(outcomes), draws, confidence, seed
    )


def difference_interval(
    a: Outcomes, b: Outcomes, *, draws: int = 10_000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """(difference, low, high) in percentage points of rate(a) - rate(b), each side resampled
    hierarchically and independently."""
    _check(a, "a")
    _check(b, "b")
    observed = 100 * (seed_mean_rate(a) - seed_mean_rate(b))
    return _interval(
        lambda rng: 100 * (_resampled_rate(a, rng) - _resampled_rate(b, rng)),
        observed,
        draws,
        confidence,
        seed,
    )


def stratified_test(a: Outcomes, b: Outcomes) -> float:
    """Two-sided p of the Cochran-Mantel-Haenszel test that the odds of success are equal, stratified by
    seed: stratum i holds the i-th seed of each policy (so a and b need as many seeds)."""
    from statsmodels.stats.contingency_tables import StratifiedTable

    _check(a, "a")
    _check(b, "b")
    if len(a) != len(b):
        raise ValueError(f"The stratified test pairs seeds: a has {len(a)} seeds, b {len(b)}.")
    tables = [
        [[int(np.sum(sa)), len(sa) - int(np.sum(sa))], [int(np.sum(sb)), len(sb) - int(np.sum(sb))]]
        for sa, sb in zip(a, b, strict=True)
    ]
    if all(t[0][1] == t[1][1] == 0 for t in tables) or all(t[0][0] == t[1][0] == 0 for t in tables):
        return 1.0  # every episode of both policies succeeded (or failed): nothing tells them apart
    result = StratifiedTable(np.array(tables, dtype=float).transpose(1, 2, 0)).test_null_odds(correction=True)
    return float(result.pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p values, in the order given (statsmodels' `multipletests(method="holm")`)."""
    from statsmodels.stats.multitest import multipletests

    if not pvalues:
        return []
    return [float(p) for p in multipletests(list(pvalues), method="holm")[1]]


def _resampled_rate(outcomes: Outcomes, rng: np.random.Generator) -> float:
    seeds = rng.integers(len(outcomes), size=len(outcomes))
    rates = []
    for i in seeds:
        episodes = np.asarray(outcomes[i])
        rates.append(episodes[rng.integers(len(episodes), size=len(episodes))].mean())
    return float(np.mean(rates))


def _interval(
    sample, observed: float, draws: int, confidence: float, seed: int
) -> tuple[float, float, float]:
    if not 0 < confidence < 1:
        raise ValueError(f"`confidence` must be in (0, 1). Got {confidence!r}.")
    rng = np.random.default_rng(seed)
    values = np.array([sample(rng) for _ in range(draws)])
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return observed, float(low), float(high)


def _check(outcomes: Outcomes, name: str) -> None:
    if not outcomes or any(len(seed) == 0 for seed in outcomes):
        raise ValueError(
            f"`{name}` needs at least one seed, each with at least one episode. Got {outcomes!r}."
        )
    if any(v not in (0, 1) for seed in outcomes for v in seed):
        raise ValueError(f"`{name}` holds 0/1 episode outcomes. Got {outcomes!r}.")
