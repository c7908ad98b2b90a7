"""What the benchmark's rollouts can and cannot tell: the budget from ACT's rollout curve, and focal_cvae
against its rivals cell by cell with a two-sided Fisher exact test.

Both read the phase rows of `lerobot_focal.bench.report.build_report` (one row per policy x scene, each
task's phases as `PhaseRate` dicts: successes, episodes, percent, 95% Wilson interval).
"""

from pathlib import Path

from lerobot_focal.bench.contenders import known_contenders, replicated_contender
from lerobot_focal.bench.presets import BenchPreset, contender_of, same_demos_label
from lerobot_focal.bench.report import TASK_LABELS, build_report, format_rate, phase_rate
from lerobot_focal.envs.phases import TASKS, phase_names

# p below this is called a difference, in every test of the reports (after Holm's adjustment for the
# pre-registered comparisons); the p-values themselves are always printed.
ALPHA = 0.05


def curve_policies(preset: BenchPreset) -> list[str]:
    """The policies with a rollout curve: the curve contender, the compared contenders, then the
    contenders that replicate one of those with another training seed."""
    policies = [preset.rollout_curve_contender, *preset.rollout_curve_compared]
    return policies + [name for name, c in known_contenders().items() if c.replicates in policies]


def read_rollout_curves(work: Path, preset: BenchPreset) -> dict[str, dict[str, list[dict]]]:
    """{policy: {gym task id: [{"step": s, "rates": {phase: PhaseRate dict}}, ...] by step}} of the
    finished `curve/*` stages (folders `<work>/curve/<step>/<label>/<task>/normal`), for each of
    `curve_policies(preset)` that has a point (their normal-trained runs)."""
    policies = curve_policies(preset)
    curves: dict[str, dict[str, list[dict]]] = {}
    for step_dir in sorted((work / "curve").glob("[0-9]*")):
        if not any(step_dir.glob("*/*/normal/eval_info.json")):
            continue
        for row in build_report([step_dir]):
            if row["policy"] not in policies:
                continue
            for task, rates in row["tasks"].items():
                if rates is not None:
                    points = curves.setdefault(row["policy"], {}).setdefault(task, [])
                    points.append({"step": int(step_dir.name), "rates": rates})
    return {
        policy: {task: sorted(points, key=lambda p: p["step"]) for task, points in curves[policy].items()}
        for policy in policies
        if policy in curves
    }


def curve_rival(policy: str, curves: dict[str, dict], preset: BenchPreset) -> str:
    """Whose curve `policy`'s rollouts are tested against: the first of its rivals (`Contender.rivals`)
    that has a curve (a second-seed focal_cvae against the second-seed ACT), else the curve contender."""
    contender = known_contenders().get(policy)
    rivals = contender.rivals if contender is not None else ()
    return next((r for r in rivals if r in curves), preset.rollout_curve_contender)


def pool_replicates(curves: dict[str, dict[str, list[dict]]]) -> dict[str, dict[str, list[dict]]]:
    """{policy: its curve with the episodes of every training seed summed} for each policy whose
    replicates (`Contender.replicates`) have curves too: at the steps where all its seeds have a point,
    successes and episodes added per phase (a rate over seeds and episodes alike; the per-seed tables
    show how far the seeds differ)."""
    groups: dict[str, list[str]] = {}
    for label in curves:
        groups.setdefault(replicated_contender(label), []).append(label)
    pooled: dict[str, dict[str, list[dict]]] = {}
    for policy, seeds in groups.items():
        if len(seeds) < 2:
            continue
        for task in curves[seeds[0]]:
            by_step = [{p["step"]: p["rates"] for p in curves[s].get(task, [])} for s in seeds]
            steps = sorted(set.intersection(*(set(b) for b in by_step)))
            if not steps:
                continue
            pooled.setdefault(policy, {})[task] = [
                {
                    "step": step,
                    "seeds": len(seeds),
                    "rates": {
                        name: vars(
                            phase_rate(
                                sum(b[step][name]["successes"] for b in by_step),
                                sum(b[step][name]["episodes"] for b in by_step),
                            )
                        )
                        for name in phase_names(task)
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


def rollout_curve_table(
    curve: dict[str, list[dict]],
    preset: BenchPreset,
    policy: str | None = None,
    against: dict[str, list[dict]] | None = None,
    against_label: str | None = None,
) -> str:
    """Per task: one row per curve step with every phase as `rate [95% CI]`, then, for the curve
    contender's curve (`policy` None), the budget line. With `against` (another policy's curve, named
    `against_label`, by default the curve contender) a compared policy's rows also give the two-sided
    Fisher p per phase against it at the same step."""
    if not curve:
        return "_No rollout-curve point finished._\n"
    lines = []
    for task, points in curve.items():
        names = phase_names(task)
        reference = {p["step"]: p["rates"] for p in (against or {}).get(task, [])}
        p_column = (
            f" Fisher p vs {against_label or preset.rollout_curve_contender} ({' / '.join(names)}) |"
            if reference
            else ""
        )
        lines += [
            f"| {TASK_LABELS[task]}: step | " + " | ".join(f"{n} %" for n in names) + " | n |" + p_column,
            "|---|" + "---|" * (len(names) + 1 + bool(reference)),
        ]
        for point in points:
            cells = [format_rate(point["rates"][n]) for n in names]
            cells.append(str(point["rates"][names[0]]["episodes"]))
            if reference:
                rival = reference.get(point["step"])
                cells.append(
                    " / ".join(f"{fisher_p(point['rates'][n], rival[n]):.2g}" for n in names)
                    if rival
                    else "-"
                )
            lines.append(f"| {point['step']} | " + " | ".join(cells) + " |")
        if policy not in (None, preset.rollout_curve_contender):
            lines.append("")
            continue
        choice = choose_budget(points, task, preset.rollout_curve_target)
        target = f"{100 * preset.rollout_curve_target:.0f}%"
        if choice["reached"]:
            verdict = f"smallest step where {names[-1]} reaches {target}: **{choice['step']}**"
        else:
            verdict = (
                f"no step up to {points[-1]['step']} reaches {target} {names[-1]}; the best is "
                f"**{choice['step']}** ({choice['rate']['percent']:.0f}%)"
            )
        lines += ["", f"{preset.rollout_curve_contender}, {TASK_LABELS[task]}: {verdict}.", ""]
    return "\n".join(lines)


def fisher_p(a: dict, b: dict) -> float:
    """Two-sided Fisher exact p-value of two PhaseRate dicts (successes of episodes)."""
    from scipy.stats import fisher_exact

    table = [
        [a["successes"], a["episodes"] - a["successes"]],
        [b["successes"], b["episodes"] - b["successes"]],
    ]
    return float(fisher_exact(table, alternative="two-sided").pvalue)


def compare_cells(rows: list[dict], contender: str, rivals: tuple[str, ...]) -> list[dict]:
    """`contender` against each rival trained on the same demonstrations (same `@scene` tag), in every
    evaluation scene both were run in: per task and phase, both rates and the Fisher p-value."""
    by_key = {(r["policy"], r["scene"]): r for r in rows}
    cells = []
    for row in rows:
        if contender_of(row["policy"]) != contender:
            continue
        for rival in rivals:
            rival_label = same_demos_label(rival, row["policy"])
            other = by_key.get((rival_label, row["scene"]))
            if other is None:
                continue
            for task in TASKS:
                mine, theirs = row["tasks"].get(task), other["tasks"].get(task)
                if mine is None or theirs is None:
                    continue
                phases = {
                    name: {
                        "contender": mine[name]["percent"],
                        "rival": theirs[name]["percent"],
                        "p": fisher_p(mine[name], theirs[name]),
                    }
                    for name in phase_names(task)
                }
                cells.append(
                    {
                        "contender": row["policy"],
                        "rival": rival_label,
                        "scene": row["scene"],
                        "task": task,
                        "episodes": (
                            next(iter(mine.values()))["episodes"],
                            next(iter(theirs.values()))["episodes"],
                        ),
                        "phases": phases,
                    }
                )
    return cells


def rival_pairings() -> dict[str, tuple[str, ...]]:
    """Contender -> the rivals it names (`Contender.rivals`), for every library or pilot contender that names
    some."""
    return {name: c.rivals for name, c in known_contenders().items() if c.rivals}


def compare_with_rivals(rows: list[dict]) -> list[dict]:
    """`compare_cells` for every contender that names its rivals, in `rival_pairings()` order."""
    return [cell for name, rivals in rival_pairings().items() for cell in compare_cells(rows, name, rivals)]


def _p_text(p: float) -> str:
    """Two significant digits, so a small p does not print as 0.00."""
    return "p<0.001" if p < 0.001 else f"p={p:.2g}"


def comparison_table(cells: list[dict]) -> str:
    """One row per (contender, rival, scene, task): each phase as `contender % vs rival % (p)`, and a
    verdict: which phases differ at p < ALPHA, in whose favour, or that the data cannot tell."""
    if not cells:
        return "_No cell has both focal_cvae and a rival evaluated._\n"
    lines = [
        "| run | rival | scene | task | phases: run % vs rival % (Fisher p) | n | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for cell in cells:
        phases = "; ".join(
            f"{name} {v['contender']:.0f} vs {v['rival']:.0f} ({_p_text(v['p'])})"
            for name, v in cell["phases"].items()
        )
        differ = [
            f"{name}: {cell['contender'] if v['contender'] > v['rival'] else cell['rival']} better"
            for name, v in cell["phases"].items()
            if v["p"] < ALPHA
        ]
        verdict = "; ".join(differ) if differ else "no phase differs (data cannot tell)"
        n = f"{cell['episodes'][0]} / {cell['episodes'][1]}"
        lines.append(
            f"| {cell['contender']} | {cell['rival']} | {cell['scene']} | {TASK_LABELS[cell['task']]} | {phases} "
            f"| {n} | {verdict} |"
        )
    return "\n".join(lines) + "\n"
