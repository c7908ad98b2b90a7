"""`results.md`, `results.json` and plots of a benchmark, in the layout of the paper's tables.

Phase success tables reuse `lerobot-focal-report` (same rows, Wilson intervals); the ablation table is
the same report restricted to the ablation rows; efficiency and the attention episode come from
`measurements.json` written by the measurement stages, the held-out learning curves from `offline.json`
({task: {run label: curve}}) written by the offline stages.
"""

import functools
import json
from pathlib import Path

from lerobot_focal.bench.analysis import protocol_cells, registered_comparisons, robustness_curves
from lerobot_focal.bench.contenders import get_contender, replicated_contender
from lerobot_focal.bench.included import (
    RECONSTRUCTED,
    curve_contender_of,
    episodes_record,
    merge_included,
    run_label_of,
)
from lerobot_focal.bench.offline import FRAME_STRIDE
from lerobot_focal.bench.presets import ABLATIONS, BenchPreset, contender_of, same_demos_label
from lerobot_focal.bench.provenance import check_comparable, machine_description, read_provenance
from lerobot_focal.bench.render import protocol_section
from lerobot_focal.bench.report import TASK_LABELS, build_report, collect_rewards, to_markdown
from lerobot_focal.bench.verdict import (
    SIGNIFICANCE,
    choose_budget,
    compare_with_rivals,
    comparison_table,
    curve_rival,
    pool_replicates,
    read_rollout_curves,
    rival_pairings,
    rollout_curve_table,
)
from lerobot_focal.constants import TASK_IDS
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS, phase_names
from lerobot_focal.errors import UserError


@functools.cache
def pyplot():
    """matplotlib's pyplot on the file-only Agg backend; matplotlib comes with the `bench` extra.

    The bench calls this before its first stage, so a missing extra is reported before hours of work.
    """
    try:
        import matplotlib
    except ModuleNotFoundError as error:
        raise UserError(
            "lerobot-focal-bench draws its plots with matplotlib, which is not installed. Install the "
            "bench extra: pip install 'lerobot_policy_focal_cvae[bench]' (or `pip install matplotlib`)."
        ) from error
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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


def seed_table(curves: dict[str, dict]) -> str:
    """Runs pooled over training seeds (`pooled_seeds`): mean [min, max] per step, and for each pooled run
    against LeRobot ACT's pooled runs on the same demonstrations the ratio of the means [the smallest and
    largest ratio over every pairing of one seed of each]. Empty when no run has a replicate."""
    pooled = pooled_seeds(curves)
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


def plot_learning_curves(offline: dict[str, dict[str, dict]], path: Path) -> None:
    """Held-out normalised action L1 vs training step, one panel per task; dashed: depth blanked."""
    tasks = [t for t, curves in offline.items() if curves]
    fig, axes = pyplot().subplots(1, len(tasks), figsize=(6 * len(tasks), 3.8), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        for i, (label, c) in enumerate(offline[task].items()):
            color = f"C{i % 10}"
            ax.plot(c["steps"], c["action_l1"], "o-", color=color, label=label)
            blanked = [
                (s, v) for s, v in zip(c["steps"], c["action_l1_depth_blanked"], strict=True) if v is not None
            ]
            if blanked:
                xs, ys = zip(*blanked, strict=True)
                ax.plot(xs, ys, "o--", color=color, alpha=0.7, label=f"{label}, depth blanked")
        ax.set_xlabel("training step")
        ax.set_ylabel("held-out action L1 (normalised)")
        # Each run is scored on held-out demos of its own training scene ("x@scene": that scene's).
        ax.set_title(f"{TASK_LABELS.get(TASK_IDS.get(task, task), task)}: held-out demonstrations")
        ax.legend(fontsize=7)
    _save_figure(fig, path)


def _save_figure(fig, path: Path) -> None:
    """Write `fig` to `path` (PNG, 120 dpi) and free it."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot().close(fig)


def plot_phase_success(rows: list[dict], path: Path) -> None:
    """Grouped bars: final-phase success (with 95% interval) per scene and policy, one panel per task."""
    tasks = [t for t in TASKS if any(r["tasks"].get(t) for r in rows)]
    fig, axes = pyplot().subplots(1, len(tasks), figsize=(6 * len(tasks), 3.6), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        final = phase_names(task)[-1]
        task_rows = [r for r in rows if r["tasks"].get(task)]
        scenes = list(dict.fromkeys(r["scene"] for r in task_rows))
        policies = list(dict.fromkeys(r["policy"] for r in task_rows))
        width = 0.8 / max(1, len(policies))
        for i, policy in enumerate(policies):
            xs, ys, errs = [], [], [[], []]
            for j, scene in enumerate(scenes):
                row = next((r for r in task_rows if r["policy"] == policy and r["scene"] == scene), None)
                if row is None:
                    continue
                rate = row["tasks"][task][final]
                xs.append(j + (i - (len(policies) - 1) / 2) * width)
                ys.append(rate["percent"])
                errs[0].append(rate["percent"] - rate["ci_low"])
                errs[1].append(rate["ci_high"] - rate["percent"])
            ax.bar(xs, ys, width, yerr=errs, capsize=2, label=policy)
        ax.set_xticks(range(len(scenes)), scenes, rotation=15)
        ax.set_ylim(0, 100)
        ax.set_ylabel(f"{final} (%)")
        ax.set_title(f"{TASK_LABELS[task]}: {final}, 95% Wilson interval")
        ax.legend(fontsize=7)
    _save_figure(fig, path)


def plot_rollout_curve(
    curve: dict[str, list[dict]],
    target: float,
    path: Path,
    *,
    policy: str,
    compared: dict[str, dict[str, list[dict]]] | None = None,
) -> None:
    """Each phase's success (95% interval) of the curve contender `policy` vs training step; dashed: the
    last phase of each `compared` policy's curve; dotted: the target."""
    fig, axes = pyplot().subplots(1, len(curve), figsize=(6 * len(curve), 3.6), squeeze=False)
    for ax, (task, points) in zip(axes[0], curve.items(), strict=True):
        names = phase_names(task)
        series = [(f"{policy}: {name}", points, name, "o-") for name in names]
        series += [
            (f"{other}: {names[-1]}", c[task], names[-1], "s--") for other, c in (compared or {}).items()
        ]
        for label, pts, name, style in series:
            rates = [p["rates"][name] for p in pts]
            ys = [r["percent"] for r in rates]
            errs = [
                [y - r["ci_low"] for y, r in zip(ys, rates, strict=True)],
                [r["ci_high"] - y for y, r in zip(ys, rates, strict=True)],
            ]
            ax.errorbar([p["step"] for p in pts], ys, yerr=errs, fmt=style, capsize=2, label=label)
        ax.axhline(100 * target, color="grey", linestyle=":", label=f"target {100 * target:.0f}%")
        ax.set_ylim(0, 100)
        ax.set_xlabel("training step")
        ax.set_ylabel("success (%), normal scene")
        ax.set_title(f"{TASK_LABELS[task]}: rollouts per checkpoint")
        ax.legend(fontsize=7)
    _save_figure(fig, path)


def plot_attention(episodes: list[dict], path: Path) -> None:
    """Fig. 5: depth vs RGB share of the decoder's cross-attention over an episode, one row per scene
    and one column per outcome (a successful and a failed episode where both were found)."""
    scenes = list(dict.fromkeys(ep["scene"] for ep in episodes))
    outcomes = list(dict.fromkeys(ep.get("outcome", "episode") for ep in episodes))
    fig, axes = pyplot().subplots(
        len(scenes), len(outcomes), figsize=(5 * len(outcomes), 3.2 * len(scenes)), squeeze=False
    )
    for ax in axes.flat:
        ax.set_visible(False)
    for ep in episodes:
        ax = axes[scenes.index(ep["scene"])][outcomes.index(ep.get("outcome", "episode"))]
        ax.set_visible(True)
        depth = ep["depth_share"]
        steps = range(len(depth))
        ax.plot(steps, [100 * d for d in depth], label="depth")
        ax.plot(steps, [100 * (1 - d) for d in depth], label="RGB")
        if ep.get("depth_share_active"):
            ax.plot(steps, [100 * d for d in ep["depth_share_active"]], label="depth, active rows")
        if ep.get("uniform_depth_share") is not None:
            ax.axhline(100 * ep["uniform_depth_share"], color="grey", linestyle=":", label="depth, uniform")
        ax.set_ylim(0, 100)
        ax.set_xlabel("step")
        ax.set_ylabel("attention share (%)")
        outcome = ep.get("outcome", "episode")
        ax.set_title(
            f"{ep['scene']}: {outcome} (seed {ep.get('seed', '?')}, max reward {ep['max_reward']:.0f})"
        )
        ax.legend(fontsize=7)
    _save_figure(fig, path)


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


def rollout_curve_section(
    curves: dict[str, dict[str, list[dict]]], preset: BenchPreset, out: Path
) -> list[str]:
    """results.md's budget section from `read_rollout_curves`: the curve contender's curve and budget,
    each compared or replicate curve with Fisher p against its `curve_rival`, the curves pooled over
    training seeds (`pool_replicates`), and rollout_curve.png."""
    compared = dict(curves)
    curve = compared.pop(preset.rollout_curve_contender, {})
    md = [
        "## The rollout curve (a diagnostic)",
        "",
        f"The budget is the preset's, declared before its runs: every contender trains for {preset.steps} "
        f"steps and is evaluated there. The curve is a diagnostic of learning speed, not a budget rule: "
        f"LeRobot `{preset.rollout_curve_contender}` trained on normal-scene demos, its checkpoint at each "
        f"step rolled out in {preset.rollout_curve_episodes} normal-scene episodes (seeds from 100000); the "
        f"table names the smallest step at which it transfers in at least "
        f"{100 * preset.rollout_curve_target:.0f}% of them, or the best step if none does.",
        "",
        rollout_curve_table(curve, preset),
    ]
    for other, points in compared.items():
        rival = curve_rival(other, curves, preset)
        against = f"; Fisher p against `{rival}`" if rival in curves else f" (`{rival}` has no curve here)"
        md += [
            f"`{other}` ({get_contender(other).paper_row}) trained on the same demos, its checkpoints at "
            f"the same steps up to the budget, the same episodes{against}:",
            "",
            rollout_curve_table(points, preset, other, against=curves.get(rival), against_label=rival),
        ]
    pooled = pool_replicates(curves)
    for policy, points in pooled.items():
        rival = curve_rival(policy, curves, preset)
        against = pooled.get(rival) if rival != policy else None
        seeds = next(iter(points.values()))[0]["seeds"]
        md += [
            f"`{policy}` pooled over its {seeds} training seeds (the episodes of every seed added up at "
            "the steps all of them reached; a rate over seeds and episodes alike)"
            + (f", Fisher p against `{rival}` pooled likewise:" if against else ":"),
            "",
            rollout_curve_table(
                points, preset, f"{policy}, pooled", against=against, against_label=f"{rival}, pooled"
            ),
        ]
    if curve:
        plot_rollout_curve(
            curve,
            preset.rollout_curve_target,
            out / "rollout_curve.png",
            policy=preset.rollout_curve_contender,
            compared={c: p for c, p in compared.items() if p.keys() <= curve.keys()},
        )
        md += ["![rollout curve](rollout_curve.png)", ""]
    return md


def report_curves(reports: list[Path]) -> dict[str, dict[str, list[dict]]]:
    """{policy: {task: points}} of the rollout curves in several results.json files (`rollout_curve` and
    `rollout_curve_compared`), e.g. a second-seed pair trained in another work dir beside the first. A
    policy may have its curve in one report only, so that no curve is silently replaced by another's."""
    curves: dict[str, dict[str, list[dict]]] = {}
    origin: dict[str, Path] = {}
    for report in reports:
        results = json.loads(report.read_text())
        found = {
            curve_contender_of(results): results.get("rollout_curve") or {},
            **results.get("rollout_curve_compared", {}),
        }
        for policy, curve in found.items():
            if not curve:
                continue
            if policy in curves:
                raise UserError(
                    f"Policy {policy!r} has a rollout curve in both {origin[policy]} and {report}: expected "
                    "each policy's curve in one report only (give the reports of disjoint runs)."
                )
            curves[policy], origin[policy] = curve, report
    return curves


def _provenance_lines(provenance: dict[str, dict | None], notes: list[str]) -> list[str]:
    """The report's provenance lines: the demos and preset the work dir's runs share, or what differs."""
    known = [r for r in provenance.values() if r is not None]
    if not known:
        return []
    if notes:
        return [f"- **mixed provenance**, marked as asked: {note}" for note in notes]
    commits = sorted({r["commit"] or "unknown" for r in known})
    first = known[0]
    return [
        f"- provenance of the {len(known)} trained run(s): demo fingerprint `{first['demo_fingerprint']}`, "
        f"preset hash `{first['preset_hash']}`, commit(s) {', '.join(f'`{c}`' for c in commits)}, "
        f"lerobot {first['versions'].get('lerobot')}, torch {first['versions'].get('torch')}, "
        f"mujoco {first['versions'].get('mujoco')}"
    ]


def check_report_target(out: Path, status: dict, *, overwrite: bool = False) -> None:
    """Refuse to replace a report in `out` that holds finished stages the work dir's `status` lacks.

    A report folder may be committed (docs/benchmarks/<preset>) and its work dir long gone: rewriting it
    from another, emptier work dir would silently drop those results. The same work dir only adds
    stages, so resumed runs and `--report-only` pass.
    """
    existing = out / "results.json"
    if overwrite or not existing.exists():
        return
    try:
        old_status = json.loads(existing.read_text()).get("status", {})
    except (json.JSONDecodeError, AttributeError) as error:
        raise UserError(
            f"{existing} is not a benchmark results.json ({error}); expected the JSON object this command "
            "writes. Pass --output <another folder>, or --overwrite-report to replace it."
        ) from error
    done = {name for name, s in status.items() if s.get("status") == "done"}
    lost = sorted(name for name, s in old_status.items() if s.get("status") == "done" and name not in done)
    if lost:
        shown = ", ".join(lost[:5]) + (f" and {len(lost) - 5} more" if len(lost) > 5 else "")
        raise UserError(
            f"{existing} holds {len(lost)} finished stage(s) that this work dir has not finished ({shown}); "
            "writing the report there would lose them. Choose: the work dir that produced it (--work-dir), "
            "a new folder (--output <folder>), or --overwrite-report to replace it."
        )


def write_results(
    preset: BenchPreset,
    work: Path,
    out: Path,
    *,
    command: str,
    status: dict,
    measurements: dict,
    offline: dict | None = None,
    offline_shift: dict | None = None,
    pending: list[str] | None = None,
    included: list[dict] | None = None,
    allow_mixed_provenance: bool = False,
) -> Path:
    """Write results.md, results.json and the plots to `out`; returns the Markdown path.

    `offline` is `offline.json` ({task: {run label: curve}}); results.json holds it as
    {run label: curve} for a one-task preset, as is for a preset of several tasks. `offline_shift`
    ({task: {run label: {scene: curve}}}, `offline_shift.json`) is held the same way. `included`
    (`load_included_reports`) fills in what the work dir lacks from reports of earlier runs of the preset;
    `status` is then `merged_status`. It replaces what `out` holds: callers check it first with
    `check_report_target`.
    """
    out.mkdir(parents=True, exist_ok=True)
    pending = pending or []
    included = included or []
    offline = {task: dict(curves) for task, curves in (offline or {}).items() if curves}
    offline_shift = {task: dict(curves) for task, curves in (offline_shift or {}).items()}
    measurements = {**measurements, "cost": dict(measurements.get("cost", {}))}
    measurements["attention"] = list(measurements.get("attention", []))
    # Finished evaluations only: <label>/<task>/<scene>/eval_info.json (not .partial or .failed-* folders).
    # Every evaluated checkpoint of a run pools into its row (eval-checkpoints/<step>/<label>/<task>/<scene>).
    finished = [
        p.parent
        for p in sorted((work / "eval").glob("*/*/*/eval_info.json"))
        + sorted((work / "eval-checkpoints").glob("*/*/*/*/eval_info.json"))
        if p.parent.name in SCENES
    ]
    rows = build_report(finished) if finished else []
    # Protocol v2: per seed, per cell, every episode; the preset's pre-registered comparisons.
    rewards = collect_rewards(finished) if finished else {}
    # The robustness curve reads each run's budget checkpoint alone, at every severity.
    at_budget = [p for p in finished if (work / "eval") in p.parents]
    by_severity = {}
    for severity in preset.robustness_severities:
        folders = sorted((work / "eval-severity" / f"{severity:g}").glob("*/*/*/eval_info.json"))
        by_severity[severity] = collect_rewards([f.parent for f in folders]) if folders else {}
    budget_rewards = collect_rewards(at_budget) if at_budget else {}
    rollout_curves = read_rollout_curves(work, preset)
    # A run is the work dir's if any of its stages ran here (a stage taken from a report carries "from").
    own_runs = {
        label for name, stage in status.items() if "from" not in stage and (label := run_label_of(name))
    }
    own_runs |= {r["policy"] for r in rows} | set(rollout_curves) | set(measurements["cost"])
    own_runs |= {label for by_label in (*offline.values(), *offline_shift.values()) for label in by_label}
    # Every run trained in this work dir: its provenance, and whether one table may hold them all.
    provenance = {
        f"{label}/{task}": read_provenance(train_dir)
        for task, gym_id in TASK_IDS.items()
        for label in sorted(own_runs)
        if (train_dir := work / "train" / label / gym_id).is_dir()
    }
    taken_from = merge_included(
        preset,
        included,
        own_runs,
        rows=rows,
        rollout_curves=rollout_curves,
        measurements=measurements,
        offline=offline,
        offline_shift=offline_shift,
        episodes=(rewards, budget_rewards, by_severity),
        provenance=provenance,
    )
    provenance_notes = check_comparable(provenance, allow_mixed=allow_mixed_provenance)
    protocol = {
        TASK_IDS[task]: {
            "cells": protocol_cells(preset, rewards, TASK_IDS[task]),
            "comparisons": registered_comparisons(preset, rewards, TASK_IDS[task]),
            "robustness": robustness_curves(preset, budget_rewards, by_severity, TASK_IDS[task]),
        }
        for task in preset.tasks
    }
    protocol = {task: parts for task, parts in protocol.items() if parts["cells"]}
    from_reports = {r["path"]: sum(s.get("from") == r["path"] for s in status.values()) for r in included}
    wall_s = sum(s.get("seconds", 0) for s in status.values())
    failed = {n: s for n, s in status.items() if s.get("status") in ("failed", "skipped")}
    md = [
        f"# Benchmark `{preset.name}`",
        "",
        f"{preset.description}.",
        "",
        f"- command: `{command}`",
        f"- machine: {machine_description()}",
        *_provenance_lines(provenance, provenance_notes),
        f"- stage time (sum of all stages, across invocations): {wall_s / 60:.1f} min",
        *(
            f"- {n} finished stage(s) taken from `{path}` (an earlier run of this preset in another work dir)"
            for path, n in from_reports.items()
        ),
        *(
            f"- run(s) taken whole from `{path}`: {', '.join(f'`{label}`' for label in sorted(labels))}"
            + ("; their episodes " + RECONSTRUCTED if "episodes" not in report else "")
            for report in included
            if (labels := taken_from.get(path := report["path"]))
        ),
        f"- data: {preset.num_demos} scripted demos per task and training scene, {preset.height}x{preset.width} top "
        f"camera RGB-D; {preset.steps} training steps at batch {preset.batch_size} for every contender; "
        f"{preset.eval_episodes} evaluation episodes per cell (seeds from 100000), episodes of "
        f"{preset.episode_length} steps",
        "",
        *protocol_section(protocol, out, TASK_LABELS),
        "## Phase success per run and scene (paper Tables 2-4)",
        "",
        "One row per run (a contender trained with one seed): `contender` (trained on normal-scene demos) "
        "or `contender@scene` (trained on that scene's demos, as in the paper's Table 3), `~seed<N>` for a "
        "seed other than the first; its evaluated checkpoints pooled. Cells: success % [95% Wilson "
        "interval over that run's episodes].",
        "",
        to_markdown(rows) if rows else "_No evaluation finished._\n",
    ]
    cells = compare_with_rivals(rows)
    if cells:
        md += [
            "## Per run, cell by cell (exploratory)",
            "",
            "Uncorrected tests of one training run against one other, so not verdicts (those are the "
            "pre-registered comparisons above, over seeds). Each run against the rivals its contender "
            "names ("
            + "; ".join(
                f"`{name}`: " + ", ".join(f"`{r}`" for r in rivals)
                for name, rivals in rival_pairings().items()
            )
            + ").",
            "",
            "Same training demonstrations (`x` against `act`, `x@scene` against `act@scene`), same "
            "evaluation scene and seeds. Two-sided Fisher exact test per phase; a phase is called different "
            f"at p < {SIGNIFICANCE}.",
            "",
            comparison_table(cells),
        ]
    if preset.rollout_curve_steps:
        md += rollout_curve_section(rollout_curves, preset, out)
    ablation_rows = [r for r in rows if contender_of(r["policy"]) in ABLATIONS]
    if len({contender_of(r["policy"]) for r in ablation_rows}) > 1:
        md += ["## Ablations (paper Tables 5-6)", "", to_markdown(ablation_rows)]
    md += [
        "## Efficiency (paper Table 7)",
        "",
        "Measured in this run on the trained checkpoints, CPU, at the benchmark's image size.",
        "",
        efficiency_table(measurements.get("cost", {})),
    ]
    if rows:
        plot_phase_success(rows, out / "phase_success.png")
        md += ["![phase success](phase_success.png)", ""]
    md += [
        "## Held-out action error (learning curves)",
        "",
        f"Normalised action L1 (training stats; mean over non-padded chunk entries, z = 0) of every saved "
        f"checkpoint on {preset.heldout_demos} held-out demos per task and training scene (seeds from "
        f"{preset.heldout_seed}, never trained on), every {FRAME_STRIDE}th frame"
        + (f" ({preset.offline_frames} of them, spread evenly)" if preset.offline_frames else "")
        + ". Depth blanked: every depth pixel set to no measurement; a ratio above 1 means the actions "
        "depend on depth. RGB blanked: every colour frame black; a ratio near 1 means the policy does "
        "not read its colour camera (its L1 can still be low: the proprioception continues a "
        "demonstration, but cannot find the object; rollouts show it).",
        "",
    ]
    for task in offline if len(preset.tasks) > 1 else list(offline)[:1]:
        if len(preset.tasks) > 1:
            md += [f"### {task}", ""]
        md.append(offline_table(offline[task]))
        if shifted := shift_table(offline[task], (offline_shift or {}).get(task, {})):
            md += [
                "In other scenes: the same held-out demonstrations re-recorded in each evaluation scene "
                "(same seeds, so the same trajectories and depth; only the light and colours change), "
                "scored at checkpoints every "
                f"{preset.shifted_heldout_every} steps; in brackets the ratio to the training scene's "
                "error at that step. A cheap signal of robustness to perception deficiency, to be "
                "confirmed by the rollouts.",
                "",
                shifted,
            ]
        if seeds := seed_table(offline[task]):
            md += [
                "Runs repeated with other training seeds (`<contender>_seed<k>`), pooled: mean [min, max] "
                "over seeds, and against LeRobot ACT the ratio of the means [range over every pairing of "
                "one seed of each]. A single-seed ratio inside that range says nothing the seeds do not.",
                "",
                seeds,
            ]
    if not offline:
        md.append(offline_table({}))
    else:
        plot_learning_curves(offline, out / "learning_curves.png")
        md += ["![learning curves](learning_curves.png)", ""]
    episodes = measurements.get("attention", [])
    if episodes:
        plot_attention(episodes, out / "attention_share.png")
        md += [
            "## Modality attention over an episode (paper Fig. 5)",
            "",
            "focal_cvae trained on normal-scene demos, queried every step, in a successful and a failed "
            "episode per scene (the first of each among the evaluation seeds; a scene where every seed "
            "tried ended one way shows that one); share of the decoder's "
            "cross-attention on depth vs RGB tokens, averaged over heads, layers and action queries. "
            "Inactive saliency rows are exactly uniform, so the share over active rows is also given, "
            "and the uniform share (depth tokens / visual tokens) is the level that means no preference.",
            "",
            attention_table(episodes),
            "![attention share](attention_share.png)",
            "",
        ]
    if pending:
        md += [
            "## Not finished yet",
            "",
            f"{len(pending)} stage(s) have not run yet; started again, the command continues with them:",
            "",
        ]
        md += [f"- {name}" for name in pending]
        md.append("")
    if failed:
        md += ["## Failed or skipped stages", "", "| stage | status | log / reason |", "|---|---|---|"]
        md += [f"| {n} | {s['status']} | {s.get('log') or s.get('reason', '')} |" for n, s in failed.items()]
        md.append("")
    path = out / "results.md"
    path.write_text("\n".join(md))
    (out / "results.json").write_text(
        json.dumps(
            {
                "preset": preset.name,
                "command": command,
                "machine": machine_description(),
                "stage_seconds": wall_s,
                "protocol": protocol,
                "phase_success": rows,
                "comparisons": cells,
                "rollout_curve_contender": preset.rollout_curve_contender,
                "rollout_curve": rollout_curves.get(preset.rollout_curve_contender, {}),
                "rollout_curve_compared": {
                    p: c for p, c in rollout_curves.items() if p != preset.rollout_curve_contender
                },
                "rollout_curve_pooled": pool_replicates(rollout_curves),
                "budget": preset.steps,  # declared by the preset; the curve below only describes
                "curve_target_step": {
                    task: choose_budget(points, task, preset.rollout_curve_target)
                    for task, points in rollout_curves.get(preset.rollout_curve_contender, {}).items()
                },
                "measurements": measurements,
                "offline": offline if len(preset.tasks) > 1 else next(iter(offline.values()), {}),
                "offline_shift": offline_shift
                if len(preset.tasks) > 1
                else next(iter((offline_shift or {}).values()), {}),
                "offline_seeds": {task: pooled_seeds(curves) for task, curves in offline.items()}
                if len(preset.tasks) > 1
                else pooled_seeds(next(iter(offline.values()), {})),
                "status": status,
                "pending": list(pending),
                "included_reports": [r["path"] for r in included],
                "provenance": provenance,
                "provenance_differences": provenance_notes,
                "episodes": episodes_record(rewards, budget_rewards, by_severity),
            },
            indent=2,
        )
    )
    return path
