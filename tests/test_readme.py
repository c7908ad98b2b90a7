"""The README's results table and figure, and docs/benchmarks/README.md's full tables (the cpu preset's
comparisons, protocol v1), say what the committed results.json files hold."""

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


def _cpu_protocol() -> dict:
    return json.loads((REPO / "docs/benchmarks/cpu/results.json").read_text())["protocol"][TASK]


def test_the_readme_results_table_is_the_reports_primary_cells():
    """The README's one table: transferred % of each policy trained and evaluated in one scene, as the
    cpu preset's report has them (ACT and ACT + depth with a trainable trunk norm)."""
    readme = (REPO / "README.md").read_text()
    assert "[docs/benchmarks/cpu/results.md](docs/benchmarks/cpu/results.md)" in readme
    rates = {
        (c["contender"], c["scene"]): c["phases"]["transferred"]["percent"]
        for c in _cpu_protocol()["cells"]
        if c["primary"]
    }
    table = _table_after(readme, "## Current results")
    assert [row[0].split("`")[1] for row in table] == ["normal", "background_color"]
    for scene, *cells in table:
        scene = scene.split("`")[1]
        policies = ("act_trainable_norm", "act_depth_trainable_norm", "focal_cvae")
        for policy, cell in zip(policies, cells, strict=True):
            assert cell.strip("*") == f"{rates[(policy, scene)]:.1f}%", (policy, scene, cell)


def test_the_readme_differences_are_the_reports():
    """The two differences the README states are the report's seed-level ones (Tables 2 and 6)."""
    readme = " ".join((REPO / "README.md").read_text().split())
    rows = {c["row"]: c["difference"] for c in _cpu_protocol()["comparisons"]}
    diff, low, high = rows["Table 2, cube"]
    assert f"trails ACT by {-diff:.1f} points (95% interval over seeds [{low:+.1f}, {high:+.1f}])" in readme
    diff, low, high = rows["Table 6, cube, + depth"]
    assert f"ahead of ACT + depth ({diff:+.1f} points [{low:+.1f}, {high:+.1f}])" in readme


def test_the_cpu_presets_comparisons_in_full_are_the_reports():
    """The full table in docs/benchmarks/README.md is the committed report's pre-registered comparisons
    (the paper's rows of docs/benchmarks/cpu/results.json, protocol v2), row for row and value for value,
    in the report's own format."""
    comparisons = _cpu_protocol()["comparisons"]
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
    table = _table_after(BENCHMARKS.read_text(), "### Campaign 1")
    assert table == expected


def test_the_readme_figure_is_the_reports():
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("## Current results") : readme.index("## Documentation")]
    for figure in re.findall(r"\]\((docs/benchmarks/cpu/[^)]+\.png)\)", section):
        assert (REPO / figure).is_file(), figure
    assert "docs/benchmarks/cpu/severity_AlohaTransferCube-v0.png" in section


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_the_readme_links_resolve():
    """Every relative link of the README names a file or folder of the repository and, with `#`, one of
    that Markdown file's headings."""
    readme = (REPO / "README.md").read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", readme)
    local = [link for link in links if not link.startswith(("http://", "https://"))]
    assert local
    for link in local:
        path, _, anchor = link.partition("#")
        target = REPO / path if path else REPO / "README.md"
        assert target.exists(), link
        if anchor:
            headings = re.findall(r"^#+ (.+)$", target.read_text(), flags=re.MULTILINE)
            assert anchor in {_anchor(h) for h in headings}, link


def test_the_readme_opens_with_the_main_job_and_the_tests():
    readme = (REPO / "README.md").read_text()
    block = readme[readme.index("```bash\n") + len("```bash\n") :].split("```")[0].splitlines()
    assert [line.split("#")[0].strip() for line in block] == [
        "bash scripts/run_main_job.sh",
        "bash scripts/test.sh",
    ]
