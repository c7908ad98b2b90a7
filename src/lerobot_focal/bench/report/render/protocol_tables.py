"""The report's Markdown tables of protocol v2 over training seeds, each a string ending in a newline:
the cells (`cells_table`), the pre-registered comparisons (`registered_comparisons_table`) and success
against severity (`severity_table`), from the entries results.json holds under "protocol".
"""

from lerobot_focal.bench.report.render.tables import format_rate
from lerobot_focal.envs.phases import phase_names


def _rate(rate: dict | None) -> str:
    return "-" if rate is None else format_rate(rate)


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


def registered_comparisons_table(entries: list[dict]) -> str:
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
