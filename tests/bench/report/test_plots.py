"""The report's figures are readable: no text over text, nothing off the canvas, axes that fill the
figure. Rendered from campaign 1's committed results (18 runs, 4 contenders, 5 scenes), the largest
report there is, and checked with matplotlib's own renderer (`plots.layout_problems`)."""

import json
from pathlib import Path

import pytest

from lerobot_focal.bench.report.render import plots
from lerobot_focal.cli.bench import main

REPO = Path(__file__).resolve().parents[3]
CAMPAIGN_1 = REPO / "docs" / "benchmarks" / "cpu"


@pytest.fixture
def checked_figures(monkeypatch):
    """Every figure a report saves, with its layout problems, by file name."""
    problems: dict[str, list[str]] = {}
    save = plots._save_figure

    def check_then_save(fig, path):
        problems[path.name] = plots.layout_problems(fig)
        save(fig, path)

    monkeypatch.setattr(plots, "_save_figure", check_then_save)
    return problems


def test_campaign_1s_figures_are_readable(tmp_path, checked_figures):
    out = tmp_path / "report"
    args = ["--preset", "cpu", "--work-dir", str(tmp_path / "work"), "--include-report", str(CAMPAIGN_1)]
    assert main([*args, "--output", str(out), "--report-only", "--allow-mixed-provenance"]) == 0
    expected = {
        "phase_success.png",
        "protocol_AlohaTransferCube-v0.png",
        "robustness_AlohaTransferCube-v0.png",
        "severity_AlohaTransferCube-v0.png",
        "rollout_curve.png",
        "learning_curves.png",
    }
    assert expected <= set(checked_figures)
    assert {name: p for name, p in checked_figures.items() if p} == {}


def test_the_checker_sees_overlapping_labels_and_empty_canvas():
    fig, axes = plots._figure(1, 1, (1.5, 1.5))
    axes[0][0].set_xticks(range(5), ["background_color"] * 5)  # five long labels in an inch and a half
    assert any("overlap" in p for p in plots.layout_problems(fig))
    fig, ax = plots.pyplot().subplots(figsize=(8, 4))
    ax.set_position([0.1, 0.1, 0.2, 0.2])  # 4% of the canvas
    assert any("axes fill 4%" in p for p in plots.layout_problems(fig))


def test_phase_success_draws_a_few_series_per_panel(tmp_path):
    rows = json.loads((CAMPAIGN_1 / "results.json").read_text())["phase_success"]
    captured = {}
    save = plots._save_figure
    plots._save_figure = lambda fig, path: captured.setdefault("fig", fig)
    try:
        plots.plot_phase_success(rows, tmp_path / "p.png")
    finally:
        plots._save_figure = save
    fig = captured["fig"]
    series = [len(ax.get_legend_handles_labels()[1]) for ax in fig.axes if ax.get_visible()]
    assert len(series) == 4 and max(series) <= 6  # one panel per contender, its runs only
