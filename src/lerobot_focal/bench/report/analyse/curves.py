"""The curves of a report: rollout curves (the curve contender's target step, a diagnostic; each other
curve against its rival's with a two-sided Fisher exact test per step; curves pooled over training seeds)
and the held-out action-error curves pooled over training seeds.

A collected rollout curve is {gym id: [{"step", "counts": {phase: {"successes", "episodes"}}}, ...]}
(`collect.collected.read_rollout_curves`); an analysed one holds "rates" (PhaseRate dicts) instead.
"""

from dataclasses import dataclass, replace

from lerobot_focal.bench.contenders import known_contenders
from lerobot_focal.bench.presets import BenchPreset, RunId
from lerobot_focal.bench.report.analyse.rates import fisher_p, rates_of
from lerobot_focal.envs.phases import phase_names

Curves = dict[str, dict[str, list[dict]]]  # {policy: {gym id: points by step}}
# {policy: {gym id: {step: {phase: Fisher p} or None where the rival has no point at that step}}}
CurveTests = dict[str, dict[str, dict[int, dict[str, float] | None]]]


def curve_rival(policy: str, curves: Curves, preset: BenchPreset) -> str:
    """Whose curve `policy`'s rollouts (a run label) are tested against: the first of its contender's
    rivals (`Contender.rivals`) trained with the same seed that has a curve ("focal_cvae~seed2000" against
    "act~seed2000"), else the curve contender."""
    run = RunId.parse(policy)
    contender = known_contenders().get(run.contender)
    rivals = (replace(run, contender=r).label for r in (contender.rivals if contender is not None else ()))
    return next((r for r in rivals if r in curves), preset.rollout_curve_contender)


def by_seedless_label(labels: list[str]) -> dict[str, list[str]]:
    """Run labels grouped by their label without the seed: each group one policy's replicates (its
    training seeds, on the same demos), in the order given ("act", "act~seed2000" -> {"act": both})."""
    groups: dict[str, list[str]] = {}
    for label in labels:
        groups.setdefault(RunId.parse(label).without_seed().label, []).append(label)
    return groups


def curve_rates(curves: Curves) -> Curves:
    """The collected curves with each point's phase counts as rates: {"step", "rates": {phase: PhaseRate
    dict}} (and "seeds" where the point pools several)."""
    return {
        policy: {
            task: [
                {
                    "step": point["step"],
                    **({"seeds": point["seeds"]} if "seeds" in point else {}),
                    "rates": rates_of(point["counts"]),
                }
                for point in points
            ]
            for task, points in curve.items()
        }
        for policy, curve in curves.items()
    }


def pool_replicates(curves: Curves) -> Curves:
    """{policy: its curve with the episodes of every training seed summed} for each policy (a run label
    without its seed) with curves of several seeds (`by_seedless_label`): at the steps where all its seeds
    have a point, successes and episodes added per phase (a rate over seeds and episodes alike; the
    per-seed tables show how far the seeds differ). Points of collected curves in, points with counts
    and "seeds" out."""
    pooled: Curves = {}
    for policy, seeds in by_seedless_label(list(curves)).items():
        if len(seeds) < 2:
            continue
        for task in curves[seeds[0]]:
            by_step = [{p["step"]: p["counts"] for p in curves[s].get(task, [])} for s in seeds]
            steps = sorted(set.intersection(*(set(b) for b in by_step)))
            if not steps:
                continue
            pooled.setdefault(policy, {})[task] = [
                {
                    "step": step,
                    "seeds": len(seeds),
                    "counts": {
                        name: {
                            "successes": sum(b[step][name]["successes"] for b in by_step),
                            "episodes": sum(b[step][name]["episodes"] for b in by_step),
                        }
                        for name in by_step[0][step]
                    },
                }
                for step in steps
            ]
    return pooled


def choose_budget(points: list[dict], task: str, target: float) -> dict:
    """The smallest step whose last phase (the task's success) reaches `target` (a fraction), or, if none
    does, the step with the highest success rate (the smallest of equals); `reached` says which."""
    if not points:
        raise ValueError(f"No rollout-curve point for {task}: run the `curve/*` stages first.")
    final = phase_names(task)[-1]
    for point in points:
        rate = point["rates"][final]
        if rate["successes"] >= target * rate["episodes"]:
            return {"step": point["step"], "reached": True, "rate": rate}
    best = max(points, key=lambda p: (p["rates"][final]["percent"], -p["step"]))
    return {"step": best["step"], "reached": False, "rate": best["rates"][final]}


def curve_tests(curve: dict[str, list[dict]], against: dict[str, list[dict]] | None) -> dict:
    """Per task that `against` has points of: per step of `curve`, each phase's Fisher p against
    `against`'s point at the same step (None where it has none)."""
    tests = {}
    for task, points in curve.items():
        reference = {p["step"]: p["rates"] for p in (against or {}).get(task, [])}
        if reference:
            tests[task] = {
                point["step"]: (
                    {n: fisher_p(rate, rival[n]) for n, rate in point["rates"].items()}
                    if (rival := reference.get(point["step"]))
                    else None
                )
                for point in points
            }
    return tests


@dataclass(frozen=True)
class RolloutCurves:
    """The rollout curves of a report, analysed (`analyse_rollout_curves`)."""

    contender: str  # the curve contender (the preset's `rollout_curve_contender`)
    curves: Curves  # every policy's curve, with rates
    pooled: Curves  # `pool_replicates`, with rates
    rivals: dict[str, str]  # policy (of `curves` or `pooled`) -> its `curve_rival`
    tests: CurveTests  # each curve but the contender's against its rival's (`curve_tests`)
    pooled_tests: CurveTests  # each pooled curve against its rival's pooled curve
    target_step: dict[str, dict]  # {gym id: `choose_budget` of the curve contender's curve}


def analyse_rollout_curves(curves: Curves, preset: BenchPreset) -> RolloutCurves:
    """Rates, target step, pooled curves and Fisher tests of the collected rollout `curves`."""
    rated = curve_rates(curves)
    pooled = curve_rates(pool_replicates(curves))
    rivals = {policy: curve_rival(policy, rated, preset) for policy in {**rated, **pooled}}
    contender = preset.rollout_curve_contender
    own = rated.get(contender, {})
    return RolloutCurves(
        contender=contender,
        curves=rated,
        pooled=pooled,
        rivals=rivals,
        tests={p: curve_tests(c, rated.get(rivals[p])) for p, c in rated.items() if p != contender},
        pooled_tests={
            p: curve_tests(c, pooled.get(rivals[p]) if rivals[p] != p else None) for p, c in pooled.items()
        },
        target_step={
            task: choose_budget(points, task, preset.rollout_curve_target) for task, points in own.items()
        },
    )


def pooled_seeds(curves: dict[str, dict]) -> dict[str, dict]:
    """The held-out curves of the runs that differ only in training seed, pooled (`by_seedless_label`).

    Returns {label: {"runs": [...], "steps": [...], "action_l1": [[one per run] per step], "mean": [...],
    "min": [...], "max": [...]}} for every label without a seed that has at least two runs (e.g. `act`
    pools `act` and `act~seed2000`), at the steps every one of those runs has scored.
    """
    pooled = {}
    for label, runs in by_seedless_label(list(curves)).items():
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
