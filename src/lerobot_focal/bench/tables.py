"""The benchmark report's Markdown tables, each a string ending in a newline (`seed_table` and
`shift_table`: "" where they have nothing to show).

Per-run tables: efficiency (`efficiency_table`), held-out action error (`offline_table`, `seed_table`,
`shift_table`), the attention episodes (`attention_table`). Protocol v2 over training seeds: the cells
(`cells_table`), the pre-registered comparisons (`comparisons_table`) and success against severity
(`severity_table`), from the entries results.json holds under "protocol". Nothing here reads a work
dir.
"""

from lerobot_focal.bench.analysis import pooled_seeds
from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import same_demos_label
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import phase_names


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


def _rate(rate: dict | None) -> str:
    return "-" if rate is None else f"{rate['percent']:.1f} [{rate['ci_low']:.1f}, {rate['ci_high']:.1f}]"


def _design(rate: dict) -> str:
    """ "3 x 30": seeds x episodes per seed (a range when the seeds differ)."""
    counts = sorted(set(rate["episodes_per_seed"]))
    per_seed = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{len(rate['seeds'])} x {per_seed}"


def cell_name(cell: dict) -> str:
    """A protocol cell's row in the tables and its series in the plots: "contender" or
    "contender@train_scene", marked " (reference)" for a reference contender."""
    trained = "" if cell["train_scene"] == "normal" else f"@{cell['train_scene']}"
    return f"{cell['contender']}{trained}" + (" (reference)" if cell["reference"] else "")


def cells_table(cells: list[dict], task: str) -> str:
    """One row per cell: its seeds x episodes and every phase's rate [95% interval]."""
    phases = phase_names(task)
    lines = [
        "| policy | rolled out in | seeds x episodes | " + " | ".join(f"{p} %" for p in phases) + " |",
        "|" + "---|" * (3 + len(phases)),
    ]
    for cell in cells:
        first = next(iter(cell["phases"].values()))
        rates = [_rate(cell["phases"].get(p)) for p in phases]
        lines.append(
            f"| {cell_name(cell)} | {cell['scene']} | {_design(first)} | " + " | ".join(rates) + " |"
        )
    return "\n".join(lines) + "\n"


def _p(value: float | None) -> str:
    if value is None:
        return "-"
    return "< 0.001" if value < 0.001 else f"{value:.3f}"


def _verdict(entry: dict) -> str:
    """The verdict, marked interim while the comparison lacks some of the declared seeds."""
    if entry.get("complete", True):
        return entry["verdict"]
    return f"interim, {len(entry['seeds'])} seed(s) of the design: {entry['verdict']}"


def comparisons_table(entries: list[dict]) -> str:
    """The paper's rows: paper values, ours with intervals, the seed-level difference in points with its
    t interval, paired-t and Holm p, the verdict; then the episode-level CMH p (Holm) as a second view."""
    lines = [
        "| paper row | phase | paper: policy / rival | policy % | rival % | difference over seeds, points "
        "[95% t] | seeds | paired t p | Holm p | verdict | episodes as replicates: CMH p (Holm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        paper = "-" if e["paper"] is None else f"{e['paper'][0]:g} / {e['paper'][1]:g}"
        head = f"| {e['row']}: `{e['policy']}` vs `{e['rival']}` | {e['phase']} | {paper} |"
        if e["status"] != "tested":
            lines.append(f"{head} - | - | - | 0 | - | - | pending: no seed with both runs evaluated | - |")
            continue
        diff, low, high = e["difference"]
        interval = (
            f"{diff:+.1f} [{low:+.1f}, {high:+.1f}]"
            if low is not None
            else f"{diff:+.1f} (untestable: {e['untestable']})"
        )
        lines.append(
            f"{head} {_rate(e['policy_rate'])} | {_rate(e['rival_rate'])} | {interval} | "
            f"{len(e['seeds'])} | {_p(e['p'])} | {_p(e['holm_p'])} | {_verdict(e)} | "
            f"{_p(e['p_cmh'])} ({_p(e['holm_p_cmh'])}) |"
        )
    return "\n".join(lines) + "\n"


def severity_table(curves: list[dict], task: str) -> str:
    """One row per (contender, scene): the last phase's rate [95% interval] at each severity."""
    final = phase_names(task)[-1]
    severities = sorted({p["severity"] for c in curves for p in c["points"]})
    lines = [
        "| policy | scene | " + " | ".join(f"{final} % at {s:g}" for s in severities) + " |",
        "|" + "---|" * (2 + len(severities)),
    ]
    for curve in curves:
        by_severity = {p["severity"]: p["phases"].get(final) for p in curve["points"]}
        cells = [_rate(by_severity.get(s)) for s in severities]
        lines.append(f"| {curve['contender']} | {curve['scene']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
