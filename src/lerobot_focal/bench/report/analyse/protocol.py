"""Uncertainty that respects how rollouts are nested: episodes within checkpoints within training seeds.

The replicate of a policy is a training run (a seed), not an episode: two trainings of one configuration
differ by tens of points. So a success rate is the mean over seeds of each seed's rate, with the 95%
interval of a hierarchical bootstrap (resample seeds, then episodes within each drawn seed). A comparison
of two policies pairs their runs by training seed (seed i of each trained on the same demos and rolled out
in the same environment seeds) and treats the seeds as the units of inference: the primary test is a
paired t-test on the per-seed success rates, with its t interval for the difference in points
(`seed_level_test`; Colas et al. 2018 for t-tests over few RL seeds). The Cochran-Mantel-Haenszel test
stratified by seed (statsmodels) counts episodes as replicates; it stays as a secondary column, to show
how much narrower the episode view is. The pre-registered comparisons of a preset are Holm-adjusted
together (statsmodels' `multipletests`), each test family on its own, and each gets one of four verdicts
(`comparison_verdict`). `detectable_difference` simulates, from a between-seed spread, the smallest difference a
design of seeds x episodes resolves (the plan prints it before anything runs).

Input of the statistics: per seed, the 0/1 outcomes of its episodes (all checkpoints of that seed
pooled), e.g. [[1, 0, 1, ...], [0, 0, 1, ...], ...].

Nothing here reads a work dir or lays out a table; `analysis.analyse` applies this to a work dir's
collected results.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lerobot_focal.bench.presets import BenchPreset, Comparison, contender_of, seed_of, train_scene_of
from lerobot_focal.bench.report.analyse.rates import ALPHA
from lerobot_focal.bench.report.collect.evals import Rewards
from lerobot_focal.envs.phases import PHASES, phase_names, phases_reached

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
        lambda rng, n: _resampled_rates(outcomes, rng, n), seed_mean_rate(outcomes), draws, confidence, seed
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
        lambda rng, n: 100 * (_resampled_rates(a, rng, n) - _resampled_rates(b, rng, n)),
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


@dataclass(frozen=True)
class SeedLevelTest:
    """A paired comparison over training seeds (`seed_level_test`).

    Attributes:
        difference: mean over seeds of rate(a) - rate(b), in points.
        low, high: its 95% t interval (None when the test cannot be computed).
        p: two-sided p of the paired t-test (None when it cannot be computed).
        reason: why not, when p is None.
    """

    difference: float
    low: float | None
    high: float | None
    p: float | None
    reason: str | None = None


# The fewest episodes per seed and side, and the fewest paired seeds, for a seed-level test at all.
MIN_EPISODES_PER_SEED = 5
MIN_PAIRED_SEEDS = 2


def seed_level_test(a: Outcomes, b: Outcomes, *, confidence: float = 0.95) -> SeedLevelTest:
    """Paired t-test over seeds on the per-seed success rates of a and b (seed i of a paired with seed
    i of b), with the t interval of the mean difference. None in place of p (and the interval) when the
    design cannot say anything: fewer than MIN_PAIRED_SEEDS pairs, fewer than MIN_EPISODES_PER_SEED
    episodes in a seed, or no variance (every pair differs by the same amount, e.g. 0 of 2 against 0 of
    2 in every seed)."""
    from scipy import stats

    _check(a, "a")
    _check(b, "b")
    if len(a) != len(b):
        raise ValueError(f"The seed-level test pairs seeds: a has {len(a)} seeds, b {len(b)}.")
    diffs = 100 * (np.array([np.mean(s) for s in a]) - np.array([np.mean(s) for s in b]))
    mean = float(diffs.mean())
    fewest = min(len(s) for s in (*a, *b))
    if len(diffs) < MIN_PAIRED_SEEDS:
        return SeedLevelTest(
            mean, None, None, None, f"{len(diffs)} paired seed(s), at least {MIN_PAIRED_SEEDS} needed"
        )
    if fewest < MIN_EPISODES_PER_SEED:
        return SeedLevelTest(
            mean, None, None, None, f"{fewest} episode(s) in a seed, at least {MIN_EPISODES_PER_SEED} needed"
        )
    sd = float(diffs.std(ddof=1))
    if sd == 0.0:
        return SeedLevelTest(mean, None, None, None, "no variance between seeds")
    half = float(stats.t.ppf(0.5 + confidence / 2, len(diffs) - 1)) * sd / np.sqrt(len(diffs))
    p = float(stats.ttest_rel(diffs, np.zeros_like(diffs)).pvalue)
    return SeedLevelTest(mean, mean - half, mean + half, p)


def detectable_difference(
    seeds: int,
    episodes_per_seed: int,
    *,
    seed_sd_points: float,
    alpha: float,
    base_percent: float = 70.0,
    power: float = 0.8,
    sims: int = 4000,
    rng_seed: int = 0,
) -> float | None:
    """The smallest difference in points (a grid of 1 point) that `seeds` paired seeds of
    `episodes_per_seed` episodes detect with the seed-level test at `alpha` in at least `power` of
    simulated campaigns; None if not even 100 points.

    Simulation: each run's true rate is its policy's rate (`base_percent` -+ half the difference) plus a
    normal between-seed deviation of `seed_sd_points`, clipped to [0, 100]; its episodes are binomial."""
    from scipy import stats

    if seeds < MIN_PAIRED_SEEDS or episodes_per_seed < MIN_EPISODES_PER_SEED:
        return None
    rng = np.random.default_rng(rng_seed)
    noise = rng.normal(0.0, seed_sd_points / 100, size=(2, sims, seeds))
    uniforms = rng.random((2, sims, seeds, episodes_per_seed))
    for diff in range(1, 101):
        centre = np.array([base_percent + diff / 2, base_percent - diff / 2])[:, None, None] / 100
        rates = np.clip(centre + noise, 0.0, 1.0)
        observed = (uniforms < rates[..., None]).mean(-1)  # (2, sims, seeds)
        d = 100 * (observed[0] - observed[1])
        sd = d.std(axis=-1, ddof=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = d.mean(-1) / (sd / np.sqrt(seeds))
        p = np.where(sd > 0, 2 * stats.t.sf(np.abs(t), seeds - 1), 1.0)
        if (p < alpha).mean() >= power:
            return float(diff)
    return None


def between_seed_sd(cells: Sequence[dict], phase: str) -> float | None:
    """The between-seed SD of a run's rate of `phase`, in points, from cells with several seeds: the
    pooled variance of the per-seed rates less their mean binomial (episode) variance."""
    variances, binomial = [], []
    for cell in cells:
        rate = cell["phases"].get(phase)
        if rate is None or len(rate["per_seed_percent"]) < 2:
            continue
        x = np.array(rate["per_seed_percent"]) / 100
        n = np.array(rate["episodes_per_seed"])
        variances.append(x.var(ddof=1))
        binomial.append(np.mean(x * (1 - x) / n))
    if not variances:
        return None
    return 100 * float(np.sqrt(max(np.mean(variances) - np.mean(binomial), 0.0)))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p values, in the order given (statsmodels' `multipletests(method="holm")`)."""
    from statsmodels.stats.multitest import multipletests

    if not pvalues:
        return []
    return [float(p) for p in multipletests(list(pvalues), method="holm")[1]]


def cell_outcomes(
    rewards: Rewards, contender: str, train_scene: str, task: str, scene: str, phase: str
) -> dict[int, list[int]]:
    """Training seed -> the 0/1 outcomes (reached `phase`) of every episode of `contender`'s run trained
    on `train_scene` demos, rolled out in `scene` (all its evaluated checkpoints pooled)."""
    cell = {}
    for (label, t, s), episodes in rewards.items():
        if (contender_of(label), train_scene_of(label), t, s) == (contender, train_scene, task, scene):
            # Sorted: the bootstrap's draws then depend on the episodes, not on the order they were read.
            cell[seed_of(label)] = sorted(int(phases_reached(task, r)[phase]) for r in episodes)
    return dict(sorted(cell.items()))


def policy_rate(outcomes: Mapping[int, Sequence[int]], **bootstrap) -> dict:
    """A cell's success: mean over seeds in percent, its hierarchical-bootstrap 95% interval, the seeds
    and their episodes."""
    rate, low, high = hierarchical_bootstrap(list(outcomes.values()), **bootstrap)
    return {
        "percent": 100 * rate,
        "ci_low": 100 * low,
        "ci_high": 100 * high,
        "seeds": list(outcomes),
        "episodes_per_seed": [len(o) for o in outcomes.values()],
        "per_seed_percent": [100 * float(np.mean(o)) for o in outcomes.values()],
    }


def protocol_cells(preset: BenchPreset, rewards: Rewards, task: str, **bootstrap) -> list[dict]:
    """Every cell of `task` with data: a contender trained on some scene's demos and rolled out in some
    scene ("primary" when the two are equal), each phase's rate over its seeds (`policy_rate`)."""
    cells = []
    for contender in preset.contenders:
        trainings = [("normal", preset.eval_scenes)]
        trainings += [(scene, (scene,)) for scene in preset.extra_train_scenes.get(contender, ())]
        for train_scene, scenes in trainings:
            for scene in scenes:
                phases = {}
                for phase in phase_names(task):
                    outcomes = cell_outcomes(rewards, contender, train_scene, task, scene, phase)
                    if outcomes:
                        phases[phase] = policy_rate(outcomes, **bootstrap)
                if phases:
                    cells.append(
                        {
                            "contender": contender,
                            "train_scene": train_scene,
                            "scene": scene,
                            "task": task,
                            "primary": train_scene == scene,
                            "reference": contender in preset.reference_contenders,
                            "phases": phases,
                        }
                    )
    return cells


def robustness_curves(
    preset: BenchPreset, at_budget: Rewards, by_severity: Mapping[float, Rewards], task: str, **bootstrap
) -> list[dict]:
    """Success against severity of every normal-trained contender in each of its other evaluation scenes,
    from its budget checkpoint: severity 0 is its normal cell, 1 its secondary cell, and in between the
    `eval-severity` rollouts (`by_severity`). Each point: every phase's rate over seeds (`policy_rate`)."""
    curves = []
    severities = sorted({0.0, *by_severity, 1.0})
    for contender in preset.contenders:
        for scene in [s for s in preset.eval_scenes if s != "normal"]:
            points = []
            for severity in severities:
                rewards, where = (
                    (at_budget, "normal")
                    if severity == 0.0
                    else (at_budget, scene)
                    if severity == 1.0
                    else (by_severity[severity], scene)
                )
                phases = {}
                for phase in phase_names(task):
                    outcomes = cell_outcomes(rewards, contender, "normal", task, where, phase)
                    if outcomes:
                        phases[phase] = policy_rate(outcomes, **bootstrap)
                if phases:
                    points.append({"severity": severity, "phases": phases})
            if len(points) > 1:
                curves.append({"contender": contender, "scene": scene, "task": task, "points": points})
    return curves


# The four verdicts on a paper row, and the two on a comparison the paper gives no values for.
SIZE_REPRODUCED = "the paper's direction and size"
DIRECTION_REPRODUCED = "the paper's direction only"
OPPOSITE = "the opposite direction"
CANNOT_TELL = "the data cannot tell"
DIFFERENT = "different"


def comparison_verdict(
    difference: Sequence[float | None], holm_p: float | None, paper: tuple[float, float] | None
) -> str:
    """One of four outcomes of a paper row, from the seed-level test (Holm-adjusted p and interval):

    - SIZE_REPRODUCED: significant (holm_p < ALPHA) in the paper's direction, and the paper's difference
      lies inside our 95% interval;
    - DIRECTION_REPRODUCED: significant in the paper's direction, the paper's difference outside it;
    - OPPOSITE: significant, the other way;
    - CANNOT_TELL: anything else, including a test that could not be computed (holm_p None).

    Without the paper's values: DIFFERENT when significant, else CANNOT_TELL."""
    observed, low, high = difference
    if holm_p is None or holm_p >= ALPHA or observed == 0:
        return CANNOT_TELL
    if paper is None:
        return DIFFERENT
    claimed = paper[0] - paper[1]
    if np.sign(observed) != np.sign(claimed):
        return OPPOSITE
    return SIZE_REPRODUCED if low <= claimed <= high else DIRECTION_REPRODUCED


def registered_comparisons(preset: BenchPreset, rewards: Rewards, task: str, **bootstrap) -> list[dict]:
    """The preset's pre-registered comparisons on `task`: each policy's and rival's rate over their common
    seeds; the seed-level test (difference in points, its t interval, p, Holm's adjustment over the
    comparisons it could test) and the verdict from it; the episode-level CMH p and bootstrap interval
    beside them. A comparison without data on both sides is "pending"."""
    entries = []
    for comparison in preset.comparisons:
        entries.append(_compare(comparison, rewards, task, bootstrap))
    tested = [e for e in entries if e["status"] == "tested"]
    for key in ("p", "p_cmh"):  # each test family is adjusted on its own
        computed = [e for e in tested if e[key] is not None]
        for entry, adjusted in zip(computed, holm([e[key] for e in computed]), strict=True):
            entry[f"holm_{key}"] = adjusted
    for entry in tested:
        entry.setdefault("holm_p", None)
        entry.setdefault("holm_p_cmh", None)
        entry["verdict"] = comparison_verdict(entry["difference"], entry["holm_p"], entry["paper"])
        # The verdict is the design's only once every declared seed of both sides is in; before, interim.
        entry["complete"] = len(entry["seeds"]) == len(preset.seeds)
    return entries


def _compare(comparison: Comparison, rewards: Rewards, task: str, bootstrap: dict) -> dict:
    phase = comparison.phase or phase_names(task)[-1]
    sides = {
        name: cell_outcomes(rewards, contender, comparison.train_scene, task, comparison.scene, phase)
        for name, contender in (("policy", comparison.policy), ("rival", comparison.rival))
    }
    common = sorted(set(sides["policy"]) & set(sides["rival"]))
    entry = {
        "row": comparison.row,
        "policy": comparison.policy,
        "rival": comparison.rival,
        "train_scene": comparison.train_scene,
        "scene": comparison.scene,
        "task": task,
        "phase": phase,
        "paper": list(comparison.paper) if comparison.paper else None,
        "seeds": common,
        "status": "tested" if common else "pending",
    }
    if not common:
        return entry
    a = {seed: sides["policy"][seed] for seed in common}
    b = {seed: sides["rival"][seed] for seed in common}
    entry["policy_rate"] = policy_rate(a, **bootstrap)
    entry["rival_rate"] = policy_rate(b, **bootstrap)
    seeds = seed_level_test(list(a.values()), list(b.values()))
    entry["test"] = "paired t over training seeds"
    entry["difference"] = [seeds.difference, seeds.low, seeds.high]
    entry["p"] = seeds.p
    if seeds.reason:
        entry["untestable"] = seeds.reason
    # Secondary, episodes as replicates: the seed-stratified CMH and the hierarchical bootstrap.
    entry["difference_episodes"] = list(difference_interval(list(a.values()), list(b.values()), **bootstrap))
    entry["p_cmh"] = stratified_test(list(a.values()), list(b.values()))
    return entry


def attempt_comparisons(
    preset: BenchPreset, rewards: Rewards, attempts: Sequence[dict], task: str, **bootstrap
) -> list[dict]:
    """Every pre-registered comparison of `task` that a run's other attempt touches, computed again with
    that attempt in the run's place (`attempts.json`: its phase counts over its evaluated episodes);
    exploratory, beside the pre-registered verdict, which follows the preset's `attempt_rule`.

    Each entry: the comparison as `registered_comparisons` gives it, its p unadjusted ("holm_p" = "p")
    and its verdict from that, and "attempt" (the run, its attempt number, status and source)."""
    entries = []
    for attempt in attempts:
        if attempt["task"] != task:
            continue
        for comparison in preset.comparisons:
            phase = comparison.phase or phase_names(task)[-1]
            run = attempt["run"]
            side = next(
                (
                    name
                    for name, contender in (("policy", comparison.policy), ("rival", comparison.rival))
                    if (contender, comparison.train_scene) == (contender_of(run), train_scene_of(run))
                    and comparison.scene == attempt["scene"]
                ),
                None,
            )
            if side is None or phase not in attempt["phases"]:
                continue
            successes, episodes = attempt["phases"][phase], attempt["episodes"]
            replaced = dict(rewards)
            threshold = dict(PHASES[task])[phase]
            replaced[(run, task, attempt["scene"])] = [threshold] * successes + [0.0] * (episodes - successes)
            entry = _compare(comparison, replaced, task, bootstrap)
            # Unadjusted: one exploratory test beside the pre-registered family.
            entry["holm_p"], entry["holm_p_cmh"] = entry.get("p"), entry.get("p_cmh")
            entry["verdict"] = comparison_verdict(entry["difference"], entry["holm_p"], entry["paper"])
            entry["attempt"] = {k: attempt[k] for k in ("run", "attempt", "status", "source")}
            entries.append(entry)
    return entries


def _resampled_rates(outcomes: Outcomes, rng: np.random.Generator, draws: int) -> np.ndarray:
    """`draws` two-stage resamples of the seed-mean rate at once: seeds with replacement, then as many
    episodes of each drawn seed as it has, with replacement."""
    lengths = np.array([len(seed) for seed in outcomes])
    table = np.zeros((len(outcomes), lengths.max()))
    for i, seed in enumerate(outcomes):
        table[i, : len(seed)] = seed
    seeds = rng.integers(len(outcomes), size=(draws, len(outcomes)))
    counts = lengths[seeds]  # (draws, seeds): episodes of each drawn seed
    picks = (rng.random((*seeds.shape, lengths.max())) * counts[..., None]).astype(int)
    valid = np.arange(lengths.max()) < counts[..., None]
    values = table[seeds[..., None], picks] * valid
    return (values.sum(-1) / counts).mean(-1)


def _interval(
    sample, observed: float, draws: int, confidence: float, seed: int
) -> tuple[float, float, float]:
    """`sample(rng, draws)` gives `draws` resampled values at once; their percentile interval."""
    if not 0 < confidence < 1:
        raise ValueError(f"`confidence` must be in (0, 1). Got {confidence!r}.")
    values = sample(np.random.default_rng(seed), draws)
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
