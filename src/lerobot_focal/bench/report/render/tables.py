"""The report's per-run Markdown tables, each a string ending in a newline (`seed_table` and
`shift_table`: "" where they have nothing to show): phase rates in the paper's layout (`phase_table`),
the rollout curves (`rollout_curve_table`), the exploratory per-run comparisons
(`run_comparisons_table`), efficiency (`efficiency_table`), held-out action error (`offline_table`,
`seed_table`, `shift_table`), the attention episodes (`attention_table`). Only formats what the analysis
computed.
"""

from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import BenchPreset, same_demos_label
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS, phase_names

TASK_LABELS = {"AlohaTransferCube-v0": "Cube transfer", "AlohaInsertion-v0": "Insertion"}


def efficiency_table(costs: dict[str, dict]) -> str:
    if not costs:
        return "_No checkpoint was measured._\n"
    ref = costs.get("act_depth")
    lines = [
        "| contender | paper row | params (M) | GFLOPs | latency (ms, batch 1) | train step (s) | FLOPs vs ACT + depth "
        "| latency vs ACT + depth |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, c in costs.items():
        ratio_f = f"{c['gflops'] / ref['gflops']:.2f}x" if ref else "-"
        ratio_l = f"{c['latency_ms'] / ref['latency_ms']:.2f}x" if ref else "-"
        lines.append(
            f"| {name} | {get_contender(name).paper_row} | {c['params_m']:.1f} | {c['gflops']:.2f} | "
            f"{c['latency_ms']:.0f} | {c['train_step_s']:.2f} | {ratio_f} | {ratio_l} |"
        )
    elsewhere = {name: c["measured_in"] for name, c in costs.items() if c.get("measured_in")}
    if elsewhere:
        lines += [
            "",
            "Measured in an earlier run, not beside the others (times compare only on the same machine "
            "load): " + "; ".join(f"{name} in `{path}`" for name, path in elsewhere.items()) + ".",
        ]
    return "\n".join(lines) + "\n"


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def offline_table(curves: dict[str, dict]) -> str:
    """Rows = runs, columns = checkpoint steps (held-out normalised action L1), then at each run's last
    step: the ratio to LeRobot ACT trained on the same demonstrations (at that step), and the ratios
    depth-blanked / normal and RGB-blanked / normal (a policy whose error barely moves without colour
    has stopped reading its camera, which the L1 itself cannot show)."""
    if not curves:
        return "_No checkpoint was scored._\n"
    steps = sorted({s for c in curves.values() for s in c["steps"]})
    lines = [
        "| run | "
        + " | ".join(f"step {s}" for s in steps)
        + " | vs ACT, same demos (last step) | depth blanked / normal (last step)"
        + " | RGB blanked / normal (last step) |",
        "|---|" + "---|" * (len(steps) + 3),
    ]
    for label, c in curves.items():
        by_step = dict(zip(c["steps"], c["action_l1"], strict=True))
        last_step, last, blanked = c["steps"][-1], c["action_l1"][-1], c["action_l1_depth_blanked"][-1]
        act = curves.get(same_demos_label("act", label))
        act_last = dict(zip(act["steps"], act["action_l1"], strict=True)).get(last_step) if act else None
        vs_act = f"{last / act_last:.2f}x" if act_last and label != same_demos_label("act", label) else "-"
        ratio = f"{blanked / last:.2f}x" if blanked is not None and last else "- (no depth)"
        no_rgb = (c.get("action_l1_rgb_blanked") or [None])[-1]
        rgb_ratio = f"{no_rgb / last:.2f}x" if no_rgb is not None and last else "- (not scored)"
        lines.append(
            f"| {label} | "
            + " | ".join(_fmt(by_step.get(s)) for s in steps)
            + f" | {vs_act} | {ratio} | {rgb_ratio} |"
        )
    return "\n".join(lines) + "\n"


def seed_table(pooled: dict[str, dict]) -> str:
    """Runs pooled over training seeds (`analyse.curves.pooled_seeds`): mean [min, max] per step, and for
    each pooled run against LeRobot ACT's pooled runs on the same demonstrations the ratio of the means
    [the smallest and largest ratio over every pairing of one seed of each]. Empty when no run has a
    replicate."""
    if not pooled:
        return ""
    steps = sorted({s for p in pooled.values() for s in p["steps"]})
    lines = [
        "| run (seeds) | " + " | ".join(f"step {s}" for s in steps) + " |",
        "|---|" + "---|" * len(steps),
    ]
    for label, p in pooled.items():
        cells = {
            s: f"{m:.3f} [{lo:.3f}, {hi:.3f}]"
            for s, m, lo, hi in zip(p["steps"], p["mean"], p["min"], p["max"], strict=True)
        }
        lines.append(f"| {label} ({len(p['runs'])}) | " + " | ".join(cells.get(s, "-") for s in steps) + " |")
    for label, p in pooled.items():
        act = pooled.get(same_demos_label("act", label))
        if act is None or act is p:
            continue
        theirs = dict(zip(act["steps"], act["action_l1"], strict=True))
        cells = {}
        for s, mine in zip(p["steps"], p["action_l1"], strict=True):
            if s in theirs:
                pairings = [m / a for m in mine for a in theirs[s]]
                mean_ratio = (sum(mine) / len(mine)) / (sum(theirs[s]) / len(theirs[s]))
                cells[s] = f"{mean_ratio:.2f}x [{min(pairings):.2f}, {max(pairings):.2f}]"
        lines.append(
            f"| {label} / {same_demos_label('act', label)} | "
            + " | ".join(cells.get(s, "-") for s in steps)
            + " |"
        )
    return "\n".join(lines) + "\n"


def shift_table(curves: dict[str, dict], shifted: dict[str, dict[str, dict]]) -> str:
    """Held-out action L1 of each run in its training scene (`curves`) and in other scenes (`shifted`,
    {label: {scene: curve}}), at every step scored in another scene; in brackets the ratio to the
    training scene's error at that step (how much the scene alone costs). Empty when nothing was scored
    in another scene."""
    scenes = [scene for scene in SCENES if any(scene in by_scene for by_scene in shifted.values())]
    if not scenes:
        return ""
    lines = [
        "| run | step | training scene | " + " | ".join(scenes) + " |",
        "|---|---|---|" + "---|" * len(scenes),
    ]
    for label, by_scene in shifted.items():
        trained = curves.get(label, {"steps": [], "action_l1": []})
        own = dict(zip(trained["steps"], trained["action_l1"], strict=True))
        values = {scene: dict(zip(c["steps"], c["action_l1"], strict=True)) for scene, c in by_scene.items()}
        for step in sorted({s for v in values.values() for s in v}):
            cells = []
            for scene in scenes:
                l1 = values.get(scene, {}).get(step)
                ratio = f" ({l1 / own[step]:.2f}x)" if l1 is not None and own.get(step) else ""
                cells.append("-" if l1 is None else f"{l1:.3f}{ratio}")
            lines.append(f"| {label} | {step} | {_fmt(own.get(step))} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def attention_table(episodes: list[dict]) -> str:
    """Episode means of the depth share: raw, over active rows only, and the uniform share."""
    lines = [
        "| scene | outcome (seed) | depth share (all rows) | depth share (active rows) | uniform share | max reward |",
        "|---|---|---|---|---|---|",
    ]
    for ep in episodes:
        raw, active = ep["depth_share"], ep.get("depth_share_active") or []
        uniform = ep.get("uniform_depth_share")
        cells = [
            f"{100 * sum(raw) / len(raw):.1f}%" if raw else "-",
            f"{100 * sum(active) / len(active):.1f}%" if active else "-",
            f"{100 * uniform:.1f}%" if uniform is not None else "-",
        ]
        outcome = f"{ep.get('outcome', '-')} ({ep.get('seed', '-')})"
        lines.append(f"| {ep['scene']} | {outcome} | {' | '.join(cells)} | {ep['max_reward']:.0f} |")
    return "\n".join(lines) + "\n"


def format_rate(rate: dict) -> str:
    """A PhaseRate dict as a table cell: `percent [95% CI low, high]`."""
    return f"{rate['percent']:.1f} [{rate['ci_low']:.1f}, {rate['ci_high']:.1f}]"


def phase_table(rows: list[dict]) -> str:
    """The paper's layout: per task its three phases as `rate [95% CI]`, then the episode count. A task
    that no row was evaluated on has no columns; a row without a task some other row has shows "-"."""
    tasks = [task for task in TASKS if any(row["tasks"][task] is not None for row in rows)] or list(TASKS)
    header = ["policy", "scene"]
    for task in tasks:
        header += [f"{TASK_LABELS[task]}: {name} %" for name in phase_names(task)] + [
            f"{TASK_LABELS[task]}: n"
        ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [row["policy"], row["scene"]]
        for task in tasks:
            rates = row["tasks"][task]
            if rates is None:
                cells += ["-"] * (len(phase_names(task)) + 1)
                continue
            cells += [format_rate(rates[name]) for name in phase_names(task)]
            cells.append(str(next(iter(rates.values()))["episodes"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def rollout_curve_table(
    curve: dict[str, list[dict]],
    preset: BenchPreset,
    *,
    tests: dict | None = None,
    against_label: str | None = None,
    target_step: dict[str, dict] | None = None,
) -> str:
    """Per task: one row per curve step with every phase as `rate [95% CI]`, then, with `target_step`
    (the curve contender's `choose_budget` per task), the budget line. With `tests` (`curve_tests`
    against another policy's curve, named `against_label`, by default the curve contender) the rows also
    give the two-sided Fisher p per phase against it at the same step."""
    if not curve:
        return "_No rollout-curve point finished._\n"
    lines = []
    for task, points in curve.items():
        names = phase_names(task)
        reference = (tests or {}).get(task)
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
                p = reference.get(point["step"])
                cells.append(" / ".join(f"{p[n]:.2g}" for n in names) if p else "-")
            lines.append(f"| {point['step']} | " + " | ".join(cells) + " |")
        if target_step is None:
            lines.append("")
            continue
        choice = target_step[task]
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


def _p_text(p: float) -> str:
    """Two significant digits, so a small p does not print as 0.00."""
    return "p<0.001" if p < 0.001 else f"p={p:.2g}"


def run_comparisons_table(cells: list[dict]) -> str:
    """One row per (contender, rival, scene, task): each phase as `contender % vs rival % (p)`, and a
    verdict: which phases differ (`per_run.compare_cells`), in whose favour, or that the data cannot tell."""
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
            if v["differs"]
        ]
        verdict = "; ".join(differ) if differ else "no phase differs (data cannot tell)"
        n = f"{cell['episodes'][0]} / {cell['episodes'][1]}"
        lines.append(
            f"| {cell['contender']} | {cell['rival']} | {cell['scene']} | {TASK_LABELS[cell['task']]} | {phases} "
            f"| {n} | {verdict} |"
        )
    return "\n".join(lines) + "\n"
