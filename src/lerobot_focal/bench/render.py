"""Markdown and plots of protocol v2's analysis (`bench.analysis`): each cell's rate over training seeds
with its hierarchical-bootstrap interval, the pre-registered comparisons with their verdicts, and the
robustness of normal-trained runs in the other scenes.

Input: the `protocol_cells` and `registered_comparisons` entries (lists of dicts, as results.json holds
them under "protocol"); nothing here reads a work dir or computes a statistic.
"""

from pathlib import Path

from lerobot_focal.bench.analysis import ALPHA
from lerobot_focal.envs.phases import phase_names


def _rate(rate: dict | None) -> str:
    return "-" if rate is None else f"{rate['percent']:.1f} [{rate['ci_low']:.1f}, {rate['ci_high']:.1f}]"


def _whiskers(rates: list[dict | None]) -> list[list[float]]:
    """matplotlib's `yerr` of rates (percent with its interval): [distances down, distances up]; 0 where
    a rate is missing."""
    return [
        [r["percent"] - r["ci_low"] if r else 0.0 for r in rates],
        [r["ci_high"] - r["percent"] if r else 0.0 for r in rates],
    ]


def _design(rate: dict) -> str:
    """ "3 x 30": seeds x episodes per seed (a range when the seeds differ)."""
    counts = sorted(set(rate["episodes_per_seed"]))
    per_seed = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{len(rate['seeds'])} x {per_seed}"


def _cell_name(cell: dict) -> str:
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
            f"| {_cell_name(cell)} | {cell['scene']} | {_design(first)} | " + " | ".join(rates) + " |"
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
    """The paper's rows: paper values, ours with intervals, the difference in points, CMH and Holm p,
    the verdict."""
    lines = [
        "| paper row | phase | paper: policy / rival | policy % | rival % | difference, points [95%] | "
        "seeds | CMH p | Holm p | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        paper = "-" if e["paper"] is None else f"{e['paper'][0]:g} / {e['paper'][1]:g}"
        head = f"| {e['row']}: `{e['policy']}` vs `{e['rival']}` | {e['phase']} | {paper} |"
        if e["status"] != "tested":
            lines.append(f"{head} - | - | - | 0 | - | - | pending: no seed with both runs evaluated |")
            continue
        diff, low, high = e["difference"]
        lines.append(
            f"{head} {_rate(e['policy_rate'])} | {_rate(e['rival_rate'])} | {diff:+.1f} [{low:+.1f}, {high:+.1f}] | "
            f"{len(e['seeds'])} | {_p(e['p'])} | {_p(e['holm_p'])} | {_verdict(e)} |"
        )
    return "\n".join(lines) + "\n"


def protocol_section(protocol: dict, out: Path, task_labels: dict[str, str]) -> list[str]:
    """The Markdown lines of the protocol section, and its plots written to `out`."""
    md = [
        "## The paper's rows: rates over training seeds (protocol v2)",
        "",
        "A policy's rate is the mean over its training seeds of each seed's rate, all its evaluated "
        "checkpoints pooled; in brackets the 95% interval of a hierarchical bootstrap (seeds, then episodes "
        "within them). A comparison pairs the seeds both policies have, gives the difference in points "
        "with its bootstrap interval and the Cochran-Mantel-Haenszel p stratified by seed; the "
        f"pre-registered comparisons are Holm-adjusted together, a verdict is called at Holm p < {ALPHA}: "
        "*reproduced* (the paper's direction), *not reproduced* (the other direction, or the paper's "
        "difference outside our interval) or *the data cannot tell*. Every other number is exploratory.",
        "",
    ]
    for task, parts in protocol.items():
        label = task_labels.get(task, task)
        primary = [c for c in parts["cells"] if c["primary"]]
        secondary = [c for c in parts["cells"] if not c["primary"]]
        if parts["comparisons"]:
            md += [f"### {label}: pre-registered comparisons", "", comparisons_table(parts["comparisons"])]
        if primary:
            md += [
                f"### {label}: primary cells (each run in its training scene)",
                "",
                cells_table(primary, task),
            ]
            name = f"protocol_{task}.png"
            plot_cells(primary, task, out / name, f"{label}: primary cells")
            md += [f"![primary cells]({name})", ""]
        if secondary:
            md += [
                f"### {label}: robustness of normal-trained runs (secondary cells, exploratory)",
                "",
                cells_table(secondary, task),
            ]
            name = f"robustness_{task}.png"
            plot_robustness([c for c in parts["cells"] if c["train_scene"] == "normal"], task, out / name)
            md += [f"![robustness]({name})", ""]
        if parts.get("robustness"):
            md += [
                f"### {label}: success against severity (normal-trained runs, budget checkpoint, exploratory)",
                "",
                "Severity 0 is the normal scene, 1 the scene as named (`--env.severity`); the same episodes' "
                "seeds at every point.",
                "",
                severity_table(parts["robustness"], task),
            ]
            name = f"severity_{task}.png"
            plot_severity(parts["robustness"], task, out / name)
            md += [f"![success against severity]({name})", ""]
    return md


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


def plot_severity(curves: list[dict], task: str, path: Path) -> None:
    """The last phase against severity, one panel per scene, one colour per contender, 95% whiskers."""
    from lerobot_focal.bench.results import _save_figure, pyplot

    plt = pyplot()
    final = phase_names(task)[-1]
    scenes = list(dict.fromkeys(c["scene"] for c in curves))
    contenders = list(dict.fromkeys(c["contender"] for c in curves))
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(scenes), figsize=(3.6 * len(scenes) + 2.5, 3.4), squeeze=False)
    for ax, scene in zip(axes[0], scenes, strict=True):
        for i, contender in enumerate(contenders):
            curve = next((c for c in curves if c["scene"] == scene and c["contender"] == contender), None)
            if curve is None:
                continue
            points = [(p["severity"], p["phases"][final]) for p in curve["points"] if final in p["phases"]]
            ax.errorbar(
                [s + (i - 1) * 0.015 for s, _ in points],
                [r["percent"] for _, r in points],
                yerr=_whiskers([r for _, r in points]),
                fmt="o-",
                capsize=2,
                color=colours(i % 10),
                label=contender,
            )
        ax.set_xlim(-0.08, 1.08)
        ax.set_ylim(-2, 102)
        ax.set_xlabel("severity")
        ax.set_ylabel(f"{final} (%)")
        ax.set_title(scene, fontsize=9)
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle("normal-trained runs: mean over seeds, 95% hierarchical bootstrap", fontsize=10)
    _save_figure(fig, path)


def plot_cells(cells: list[dict], task: str, path: Path, title: str) -> None:
    """Bars of every phase per cell (one panel per rolled-out scene), contenders side by side in distinct
    colours, 95% whiskers; a zero rate is drawn as a marker on the axis so that it is seen."""
    from lerobot_focal.bench.results import _save_figure, pyplot

    plt = pyplot()
    phases = phase_names(task)
    scenes = list(dict.fromkeys(c["scene"] for c in cells))
    names = list(dict.fromkeys(_cell_name(c) for c in cells))
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.5 * len(scenes) + 2.5, 3.6), squeeze=False)
    width = 0.8 / max(1, len(names))
    for ax, scene in zip(axes[0], scenes, strict=True):
        for i, name in enumerate(names):
            cell = next((c for c in cells if c["scene"] == scene and _cell_name(c) == name), None)
            if cell is None:
                continue
            xs = [j + (i - (len(names) - 1) / 2) * width for j in range(len(phases))]
            rates = [cell["phases"].get(p) for p in phases]
            ys = [r["percent"] if r else 0.0 for r in rates]
            colour = colours(i % 10)
            ax.bar(xs, ys, width, yerr=_whiskers(rates), capsize=2, color=colour, label=name)
            zeros = [x for x, y in zip(xs, ys, strict=True) if y == 0]
            ax.plot(zeros, [0.8] * len(zeros), "v", color=colour, markersize=5, clip_on=False)
        ax.set_xticks(range(len(phases)), phases)
        ax.set_ylim(0, 100)
        ax.set_ylabel("success (%)")
        ax.set_title(f"rolled out in {scene}", fontsize=9)
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(f"{title}: mean over seeds, 95% hierarchical bootstrap", fontsize=10)
    _save_figure(fig, path)


def plot_robustness(cells: list[dict], task: str, path: Path) -> None:
    """The last phase of each normal-trained contender in each scene it was rolled out in, 95% whiskers,
    one colour per contender (scenes are categories: no line joins them)."""
    from lerobot_focal.bench.results import _save_figure, pyplot

    plt = pyplot()
    final = phase_names(task)[-1]
    scenes = list(dict.fromkeys(c["scene"] for c in cells))
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    colours = plt.get_cmap("tab10")
    for i, name in enumerate(dict.fromkeys(_cell_name(c) for c in cells)):
        points = [(scenes.index(c["scene"]), c["phases"].get(final)) for c in cells if _cell_name(c) == name]
        points = [(x, r) for x, r in points if r is not None]
        offset = (i - 1.5) * 0.06
        ax.errorbar(
            [x + offset for x, _ in points],
            [r["percent"] for _, r in points],
            yerr=_whiskers([r for _, r in points]),
            fmt="o",
            capsize=2,
            color=colours(i % 10),
            label=name,
        )
    ax.set_xticks(range(len(scenes)), scenes, rotation=15)
    ax.set_ylim(-2, 102)
    ax.set_ylabel(f"{final} (%)")
    ax.set_title("normal-trained runs in each scene: mean over seeds, 95% hierarchical bootstrap", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    _save_figure(fig, path)
