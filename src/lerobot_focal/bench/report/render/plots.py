"""The benchmark report's plots (matplotlib, file-only Agg backend), each written to a PNG.

Per-run rows and curves: phase success per scene (`plot_phase_success`), the rollout curve
(`plot_rollout_curve`), the held-out learning curves (`plot_learning_curves`), the modality attention
over an episode (`plot_attention`). Protocol v2 over training seeds: the primary cells
(`plot_cells`), the secondary cells (`plot_robustness`) and success against severity (`plot_severity`).
Nothing here reads a work dir or computes a statistic.
"""

import functools
from pathlib import Path

from lerobot_focal.bench.report.render.protocol_tables import cell_name
from lerobot_focal.bench.report.render.tables import TASK_LABELS
from lerobot_focal.constants import TASK_IDS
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


def _figure(rows: int, cols: int, size: tuple[float, float]):
    """A figure of rows x cols panels under matplotlib's constrained layout, which makes room for titles,
    tick labels and legends outside the axes (tight_layout squeezes axes that have them)."""
    return pyplot().subplots(rows, cols, figsize=size, squeeze=False, layout="constrained")


def _legend_outside(ax) -> None:
    """The panel's legend to the right of its axes, off the data."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def layout_problems(fig, *, min_axes_share: float = 0.4) -> list[str]:
    """What makes `fig` hard to read, as sentences (empty when none): two texts whose boxes overlap, a
    text outside the canvas, axes that fill less than `min_axes_share` of the figure."""
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    # Tick labels are drawn only for ticks inside the view limits; the others exist but are never drawn.
    all_ticks = set()
    drawn_ticks = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            all_ticks |= {t.label1 for t in axis.get_major_ticks() + axis.get_minor_ticks()}
            drawn_ticks |= {t.label1 for t in axis._update_ticks()}
    texts = [
        t
        for t in fig.findobj(Text)
        if t.get_visible() and t.get_text().strip() and (t not in all_ticks or t in drawn_ticks)
    ]
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    problems = []
    for i, (text_a, a) in enumerate(boxes):
        if a.x0 < canvas.x0 - 1 or a.x1 > canvas.x1 + 1 or a.y0 < canvas.y0 - 1 or a.y1 > canvas.y1 + 1:
            problems.append(f"text {text_a!r} lies outside the figure")
        for text_b, b in boxes[i + 1 :]:
            width = min(a.x1, b.x1) - max(a.x0, b.x0)
            height = min(a.y1, b.y1) - max(a.y0, b.y0)
            if width > 1 and height > 1:
                problems.append(f"texts {text_a!r} and {text_b!r} overlap")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    share = sum(
        ax.get_window_extent(renderer).width * ax.get_window_extent(renderer).height for ax in visible
    )
    share /= canvas.width * canvas.height
    if share < min_axes_share:
        problems.append(
            f"the axes fill {100 * share:.0f}% of the figure (at least {100 * min_axes_share:.0f}%)"
        )
    return problems


def _save_figure(fig, path: Path) -> None:
    """Write `fig` to `path` (PNG, 120 dpi) and free it."""
    fig.savefig(path, dpi=120)
    pyplot().close(fig)


def _whiskers(rates: list[dict | None]) -> list[list[float]]:
    """matplotlib's `yerr` of rates (percent with its interval): [distances down, distances up]; 0 where
    a rate is missing."""
    return [
        [r["percent"] - r["ci_low"] if r else 0.0 for r in rates],
        [r["ci_high"] - r["percent"] if r else 0.0 for r in rates],
    ]


def _rates_at(ax, points: list[tuple[float, dict]], *, offset: float, fmt: str, color, label: str) -> None:
    """One series of (x, rate) points: percent with 95% whiskers, x shifted by `offset` so that series
    side by side do not hide one another."""
    ax.errorbar(
        [x + offset for x, _ in points],
        [r["percent"] for _, r in points],
        yerr=_whiskers([r for _, r in points]),
        fmt=fmt,
        capsize=2,
        color=color,
        label=label,
    )


def plot_phase_success(rows: list[dict], path: Path) -> None:
    """Grouped bars: final-phase success (95% Wilson interval) per scene, one panel per task and
    contender, its runs (seeds, training scenes) side by side: a few series per panel, never all runs."""
    from lerobot_focal.bench.presets import contender_of

    panels = []
    for task in TASKS:
        task_rows = [r for r in rows if r["tasks"].get(task)]
        for contender in dict.fromkeys(contender_of(r["policy"]) for r in task_rows):
            panels.append((task, contender, [r for r in task_rows if contender_of(r["policy"]) == contender]))
    cols = 1  # five scenes' names and the runs' legend need the width
    n_rows = len(panels)
    fig, axes = _figure(n_rows, cols, (10.0, 2.8 * n_rows))
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax, (task, contender, panel_rows) in zip(axes.flat, panels, strict=False):
        final = phase_names(task)[-1]
        scenes = list(dict.fromkeys(r["scene"] for r in panel_rows))
        runs = list(dict.fromkeys(r["policy"] for r in panel_rows))
        width = 0.8 / max(1, len(runs))
        for i, run in enumerate(runs):
            xs, rates = [], []
            for j, scene in enumerate(scenes):
                row = next((r for r in panel_rows if r["policy"] == run and r["scene"] == scene), None)
                if row is not None:
                    xs.append(j + (i - (len(runs) - 1) / 2) * width)
                    rates.append(row["tasks"][task][final])
            ax.bar(xs, [r["percent"] for r in rates], width, yerr=_whiskers(rates), capsize=2, label=run)
        ax.set_xticks(range(len(scenes)), scenes, fontsize=8)
        ax.set_ylim(0, 100)
        ax.set_ylabel(f"{final} (%)")
        ax.set_title(f"{TASK_LABELS[task]}: {contender}", fontsize=9)
        _legend_outside(ax)
    fig.suptitle("per run: final phase, 95% Wilson interval", fontsize=10)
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
    fig, axes = _figure(1, len(curve), (8 * len(curve), 3.6))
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
        _legend_outside(ax)
    _save_figure(fig, path)


def plot_learning_curves(offline: dict[str, dict[str, dict]], path: Path) -> None:
    """Held-out normalised action L1 vs training step, one panel per task; dashed: depth blanked."""
    tasks = [t for t, curves in offline.items() if curves]
    fig, axes = _figure(1, len(tasks), (9 * len(tasks), 4.2))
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
        _legend_outside(ax)
    _save_figure(fig, path)


def plot_attention(episodes: list[dict], path: Path) -> None:
    """Fig. 5: depth vs RGB share of the decoder's cross-attention over an episode, one row per scene
    and one column per outcome (a successful and a failed episode where both were found)."""
    scenes = list(dict.fromkeys(ep["scene"] for ep in episodes))
    outcomes = list(dict.fromkeys(ep.get("outcome", "episode") for ep in episodes))
    fig, axes = _figure(len(scenes), len(outcomes), (6.5 * len(outcomes), 3.2 * len(scenes)))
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
            f"{ep['scene']}: {outcome} (seed {ep.get('seed', '?')}, max reward {ep['max_reward']:.0f})",
            fontsize=9,
        )
        _legend_outside(ax)
    _save_figure(fig, path)


def plot_severity(curves: list[dict], task: str, path: Path) -> None:
    """The last phase against severity, one panel per scene, one colour per contender, 95% whiskers."""
    plt = pyplot()
    final = phase_names(task)[-1]
    scenes = list(dict.fromkeys(c["scene"] for c in curves))
    contenders = list(dict.fromkeys(c["contender"] for c in curves))
    colours = plt.get_cmap("tab10")
    fig, axes = _figure(1, len(scenes), (3.6 * len(scenes) + 2.5, 3.4))
    for ax, scene in zip(axes[0], scenes, strict=True):
        for i, contender in enumerate(contenders):
            curve = next((c for c in curves if c["scene"] == scene and c["contender"] == contender), None)
            if curve is None:
                continue
            points = [(p["severity"], p["phases"][final]) for p in curve["points"] if final in p["phases"]]
            _rates_at(ax, points, offset=(i - 1) * 0.015, fmt="o-", color=colours(i % 10), label=contender)
        ax.set_xlim(-0.08, 1.08)
        ax.set_ylim(-2, 102)
        ax.set_xlabel("severity")
        ax.set_ylabel(f"{final} (%)")
        ax.set_title(scene, fontsize=9)
    _legend_outside(axes[0][-1])
    fig.suptitle("normal-trained runs: mean over seeds, 95% hierarchical bootstrap", fontsize=10)
    _save_figure(fig, path)


def plot_cells(cells: list[dict], task: str, path: Path, title: str) -> None:
    """Bars of every phase per cell (one panel per rolled-out scene), its contenders side by side in
    distinct colours, 95% whiskers, one legend below the panels; a zero rate is drawn as a marker on the
    axis so that it is seen."""
    plt = pyplot()
    phases = phase_names(task)
    scenes = list(dict.fromkeys(c["scene"] for c in cells))
    names = list(dict.fromkeys(cell_name(c) for c in cells))  # one colour per cell name in every panel
    in_panel = {
        scene: [n for n in names if any(cell_name(c) == n and c["scene"] == scene for c in cells)]
        for scene in scenes
    }
    most = max(len(v) for v in in_panel.values())
    colours = plt.get_cmap("tab10")
    # Bars a quarter of an inch wide (the axes at least 3.5 inches) and room for the axis labels; one
    # legend below the panels.
    panel_width = max(3.5, 0.25 * len(phases) * most) + 1.0
    fig, axes = _figure(1, len(scenes), (panel_width * len(scenes), 3.6 + 0.2 * -(-len(names) // 2)))
    width = 0.8 / most
    for ax, scene in zip(axes[0], scenes, strict=True):
        present = in_panel[scene]
        for i, name in enumerate(present):
            cell = next(c for c in cells if c["scene"] == scene and cell_name(c) == name)
            xs = [j + (i - (len(present) - 1) / 2) * width for j in range(len(phases))]
            rates = [cell["phases"].get(p) for p in phases]
            ys = [r["percent"] if r else 0.0 for r in rates]
            colour = colours(names.index(name) % 10)
            ax.bar(xs, ys, width, yerr=_whiskers(rates), capsize=2, color=colour, label=name)
            zeros = [x for x, y in zip(xs, ys, strict=True) if y == 0]
            if zeros:  # (an empty unclipped line has no extent, which collapses the constrained layout)
                ax.plot(zeros, [0.8] * len(zeros), "v", color=colour, markersize=5, clip_on=False)
        ax.set_xticks(range(len(phases)), phases, fontsize=8)
        ax.set_ylim(0, 100)
        ax.set_ylabel("success (%)")
        ax.set_title(f"rolled out in {scene}", fontsize=9)
    handles = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    fig.legend(handles.values(), handles.keys(), loc="outside lower center", ncols=2, fontsize=7)
    fig.suptitle(f"{title}: mean over seeds, 95% hierarchical bootstrap", fontsize=10)
    _save_figure(fig, path)


def plot_robustness(cells: list[dict], task: str, path: Path) -> None:
    """The last phase of each normal-trained contender in each scene it was rolled out in, 95% whiskers,
    one colour per contender (scenes are categories: no line joins them)."""
    plt = pyplot()
    final = phase_names(task)[-1]
    scenes = list(dict.fromkeys(c["scene"] for c in cells))
    fig, axes = _figure(1, 1, (8.5, 3.6))
    ax = axes[0][0]
    colours = plt.get_cmap("tab10")
    for i, name in enumerate(dict.fromkeys(cell_name(c) for c in cells)):
        points = [(scenes.index(c["scene"]), c["phases"].get(final)) for c in cells if cell_name(c) == name]
        points = [(x, r) for x, r in points if r is not None]
        _rates_at(ax, points, offset=(i - 1.5) * 0.06, fmt="o", color=colours(i % 10), label=name)
    ax.set_xticks(range(len(scenes)), scenes, rotation=15)
    ax.set_ylim(-2, 102)
    ax.set_ylabel(f"{final} (%)")
    ax.set_title("normal-trained runs in each scene: mean over seeds, 95% hierarchical bootstrap", fontsize=9)
    _legend_outside(ax)
    _save_figure(fig, path)
