"""Uncertainty that respects how rollouts are nested: episodes within checkpoints within training seeds.

The replicate of a policy is a training run (a seed), not an episode: two trainings of one configuration
differ by tens of points. So a success rate is the mean over seeds of each seed's rate, its interval comes
from a hierarchical bootstrap (resample seeds, then episodes within each drawn seed), and a comparison of
two policies is stratified by seed: the Cochran-Mantel-Haenszel test (statsmodels), with the i-th seed of
each policy forming stratum i, next to the difference in points with its hierarchical-bootstrap interval.
The pre-registered comparisons of a preset are Holm-adjusted together (statsmodels' `multipletests`).

Input of the statistics: per seed, the 0/1 outcomes of its episodes (all checkpoints of that seed
pooled), e.g. [[1, 0, 1, ...], [0, 0, 1, ...], ...].

`analyse` gives everything a report states about a work dir's collected results (`bench.collect`):
protocol v2 per task, the exploratory per-run comparisons and pooled rollout curves of `bench.verdict`,
the held-out curves pooled over training seeds (`pooled_seeds`) and the provenance check. Nothing here
reads a work dir or lays out a table.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lerobot_focal.bench.contenders import replicated_contender
from lerobot_focal.bench.presets import BenchPreset, Comparison, contender_of, seed_of, train_scene_of
from lerobot_focal.bench.provenance import check_comparable
from lerobot_focal.bench.report import Rewards
from lerobot_focal.bench.verdict import choose_budget, compare_with_rivals, pool_replicates
from lerobot_focal.constants import TASK_IDS
from lerobot_focal.envs.phases import phase_names, phases_reached

if TYPE_CHECKING:  # the input's type only: collecting is the layer below
    from lerobot_focal.bench.collect import Collected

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


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p values, in the order given (statsmodels' `multipletests(method="holm")`)."""
    from statsmodels.stats.multitest import multipletests

    if not pvalues:
        return []
    return [float(p) for p in multipletests(list(pvalues), method="holm")[1]]


# A comparison's p below which it is called different (after Holm's adjustment for pre-registered ones).
ALPHA = 0.05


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


def verdict(difference: tuple[float, float, float], holm_p: float, paper: tuple[float, float] | None) -> str:
    """The plain verdict on a paper row: "reproduced" (different at ALPHA after Holm, in the paper's
    direction), "not reproduced" (different the other way, or the paper's difference lies outside our 95%
    interval) or "the data cannot tell"."""
    observed, low, high = difference
    if paper is None:
        return "different" if holm_p < ALPHA else "the data cannot tell"
    claimed = paper[0] - paper[1]
    if holm_p < ALPHA and np.sign(observed) == np.sign(claimed) != 0:
        return "reproduced"
    if holm_p < ALPHA or not low <= claimed <= high:
        return "not reproduced"
    return "the data cannot tell"


def registered_comparisons(preset: BenchPreset, rewards: Rewards, task: str, **bootstrap) -> list[dict]:
    """The preset's pre-registered comparisons on `task`: each policy's and rival's rate over their common
    seeds, the difference in points with its interval, the seed-stratified CMH p, Holm's adjustment over
    the comparisons that have data, and the verdict. A comparison without data on both sides is
    "pending"."""
    entries = []
    for comparison in preset.comparisons:
        entries.append(_compare(comparison, rewards, task, bootstrap))
    tested = [e for e in entries if e["status"] == "tested"]
    for entry, adjusted in zip(tested, holm([e["p"] for e in tested]), strict=True):
        entry["holm_p"] = adjusted
        entry["verdict"] = verdict(entry["difference"], adjusted, entry["paper"])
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
    entry["difference"] = list(difference_interval(list(a.values()), list(b.values()), **bootstrap))
    entry["p"] = stratified_test(list(a.values()), list(b.values()))
    return entry


def pooled_seeds(curves: dict[str, dict]) -> dict[str, dict]:
    """The held-out curves of runs that repeat one contender with other training seeds, pooled.

    Returns {label: {"runs": [...], "steps": [...], "action_l1": [[one per run] per step], "mean": [...],
    "min": [...], "max": [...]}} for every label with at least two runs (itself and its replicates, e.g.
    `act` and `act_seed2`), at the steps every one of those runs has scored.
    """
    groups: dict[str, list[str]] = {}
    for label in curves:
        groups.setdefault(replicated_contender(label), []).append(label)
    pooled = {}
    for label, runs in groups.items():
        if len(runs) < 2:
            continue
        by_run = [dict(zip(curves[r]["steps"], curves[r]["action_l1"], strict=True)) for r in runs]
        steps = sorted(set.intersection(*(set(values) for values in by_run)))
        values = [[values[s] for values in by_run] for s in steps]  # (steps, runs)
        pooled[label] = {
            "runs": runs,
            "steps": steps,
            "action_l1": values,
            "mean": [sum(v) / len(v) for v in values],
            "min": [min(v) for v in values],
            "max": [max(v) for v in values],
        }
    return pooled


@dataclass(frozen=True)
class Analysis:
    """What a report states about the collected results (`analyse`); task keys as `Collected`'s."""

    protocol: dict[str, dict]  # {gym id: {"cells", "comparisons", "robustness"}}, tasks with cells only
    run_comparisons: list[dict]  # per-run Fisher cells against each contender's rivals (exploratory)
    offline_seeds: dict[str, dict]  # {task: `pooled_seeds` of its held-out curves}
    rollout_curve_pooled: dict  # `pool_replicates` of the rollout curves
    curve_target_step: dict[str, dict]  # {gym id: `choose_budget` of the curve contender's curve}
    provenance_differences: list[str]  # `check_comparable`'s notes (only with mixed provenance allowed)


def analyse(preset: BenchPreset, results: "Collected", *, allow_mixed_provenance: bool = False) -> Analysis:
    """Protocol v2 per task of `preset` (cells, pre-registered comparisons, robustness curves), the
    exploratory per-run comparisons, the seed-pooled curves and the provenance check of `results`.

    Raises UserError when the runs' provenance differs, unless `allow_mixed_provenance`.
    """
    provenance_notes = check_comparable(results.provenance, allow_mixed=allow_mixed_provenance)
    protocol = {
        TASK_IDS[task]: {
            "cells": protocol_cells(preset, results.rewards, TASK_IDS[task]),
            "comparisons": registered_comparisons(preset, results.rewards, TASK_IDS[task]),
            "robustness": robustness_curves(
                preset, results.budget_rewards, results.by_severity, TASK_IDS[task]
            ),
        }
        for task in preset.tasks
    }
    curve = results.rollout_curves.get(preset.rollout_curve_contender, {})
    return Analysis(
        protocol={task: parts for task, parts in protocol.items() if parts["cells"]},
        run_comparisons=compare_with_rivals(results.rows),
        offline_seeds={task: pooled_seeds(curves) for task, curves in results.offline.items()},
        rollout_curve_pooled=pool_replicates(results.rollout_curves),
        curve_target_step={
            task: choose_budget(points, task, preset.rollout_curve_target) for task, points in curve.items()
        },
        provenance_differences=provenance_notes,
    )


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
