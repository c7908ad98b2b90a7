"""The README's headline tables, and docs/benchmarks/README.md's tables of protocol v1, say what the
committed results.json files hold."""

import json
import re
from pathlib import Path

from lerobot_focal.bench.report.render.protocol_tables import registered_comparisons_table

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = REPO / "docs/benchmarks/README.md"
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


def test_the_protocol_v1_table_matches_its_report():
    counts = _counts(REPO / "docs/benchmarks/cpu_v1/results.json")
    table = _table_after(BENCHMARKS.read_text(), "## Protocol v1")
    assert [row[0] for row in table] == ["normal", "dim", "shadow", "background_color"]
    for scene, *cells in table:
        for policy, cell in zip(("act", "act_depth", "focal_cvae"), cells[:3], strict=True):
            assert _ints(cell) == counts[(policy, scene)], (policy, scene, cell)


def test_the_protocol_v1_table_3_cell_matches_its_report():
    counts = _counts(REPO / "docs/benchmarks/cpu_v1/background_color/results.json")
    table = _table_after(BENCHMARKS.read_text(), "Trained and evaluated in background_color")
    for run, *cells in table:
        label = run.split("`")[1]
        found = tuple(int(cell.split("/")[0].strip("* ")) for cell in cells)
        assert found == counts[(label, "background_color")], (label, cells)


def test_the_campaign_headline_is_the_reports_comparisons():
    """Campaign 1's headline in the README is the committed report's pre-registered comparisons (the
    paper's rows of docs/benchmarks/cpu/results.json, protocol v2), row for row and value for value, in
    the report's own format."""
    readme = (REPO / "README.md").read_text()
    results = json.loads((REPO / "docs/benchmarks/cpu/results.json").read_text())
    comparisons = results["protocol"][TASK]["comparisons"]
    assert [c["row"] for c in comparisons] == [
        "Table 2, cube",
        "Table 3, cube",
        "Table 5, cube, + depth",
        "Table 6, cube, + depth",
    ]
    expected = [
        [cell.strip() for cell in line.strip("|").split("|")]
        for line in registered_comparisons_table(comparisons).splitlines()[2:]
    ]
    table = _table_after(readme, "### Campaign 1")
    assert table == expected


def test_the_campaign_figure_is_the_reports():
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("### Campaign 1") : readme.index("### Insertion pilot")]
    for figure in re.findall(r"\]\((docs/benchmarks/cpu/[^)]+\.png)\)", section):
        assert (REPO / figure).is_file(), figure
    assert "docs/benchmarks/cpu/severity_AlohaTransferCube-v0.png" in section
