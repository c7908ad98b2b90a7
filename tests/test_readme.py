"""The README's headline tables say what the committed results.json files hold."""

import json
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PHASES = ("touched", "lifted", "transferred")
TASK = "AlohaTransferCube-v0"


def _counts(results: Path) -> dict[tuple[str, str], tuple[int, ...]]:
    rows = json.loads(results.read_text())["phase_success"]
    return {
        (r["policy"], r["scene"]): tuple(r["tasks"][TASK][phase]["successes"] for phase in PHASES)
        for r in rows
    }


def _table_after(text: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after `heading` (header and rule rows dropped)."""
    lines = text[text.index(heading) :].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    table = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        table.append([cell.strip() for cell in line.strip("|").split("|")])
    return table


def _ints(cell: str) -> tuple[int, ...]:
    return tuple(int(n) for n in re.findall(r"(\d+)(?: / 30)?", cell.split("(")[0]))


def test_the_headline_table_matches_the_cpu_report():
    readme = (REPO / "README.md").read_text()
    counts = _counts(REPO / "docs/benchmarks/cpu_v1/results.json")
    table = _table_after(readme, "### Protocol v1")
    assert [row[0] for row in table] == ["normal", "dim", "shadow", "background_color"]
    for scene, *cells in table:
        for policy, cell in zip(("act", "act_depth", "focal_cvae"), cells[:3], strict=True):
            assert _ints(cell) == counts[(policy, scene)], (policy, scene, cell)


def test_the_table_3_cell_matches_its_report():
    readme = (REPO / "README.md").read_text()
    counts = _counts(REPO / "docs/benchmarks/cpu_v1/background_color/results.json")
    table = _table_after(readme, "Trained and evaluated in background_color")
    for run, *cells in table:
        label = run.split("`")[1]
        found = tuple(int(cell.split("/")[0].strip("* ")) for cell in cells)
        assert found == counts[(label, "background_color")], (label, cells)


def test_the_campaign_table_matches_its_report():
    """Campaign 1's cells in the README: each row's seeds x episodes and phase rates [95% interval] are
    the committed report's (docs/benchmarks/cpu/results.json, protocol v2)."""
    readme = (REPO / "README.md").read_text()
    results = json.loads((REPO / "docs/benchmarks/cpu/results.json").read_text())
    cells = {}
    for cell in results["protocol"][TASK]["cells"]:
        trained = "" if cell["train_scene"] == "normal" else f"@{cell['train_scene']}"
        cells[(cell["contender"] + trained, cell["scene"])] = cell
    table = _table_after(readme, "### Campaign 1")
    assert table, "no campaign table in the README"
    for policy, scene, design, *rates in table:
        cell = cells[(policy.strip("`"), scene)]
        first = cell["phases"][PHASES[0]]
        assert design == f"{len(first['seeds'])} x {first['episodes_per_seed'][0]}", (policy, scene)
        for phase, text in zip(PHASES, rates, strict=True):
            rate = cell["phases"][phase]
            assert text == f"{rate['percent']:.1f} [{rate['ci_low']:.1f}, {rate['ci_high']:.1f}]", (
                policy,
                phase,
            )
