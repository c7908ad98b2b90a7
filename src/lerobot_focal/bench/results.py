"""The benchmark's report entry points: `write_results` (results.md, results.json and plots of a work dir)
and `check_report_target` (never replace a report by an emptier one).

A report is made in three steps: collect (`bench.collect`: the work dir and any included reports into
one `Collected` object), analyse (`bench.analysis.analyse`: protocol v2's rates, intervals, tests and
verdicts, the exploratory per-run comparisons), render (`bench.render`, with `bench.tables` and
`bench.plots`). The names below that come from those modules are re-exported for the CLI, the tests and
the scripts in studies/.
"""

import json
from pathlib import Path

from lerobot_focal.bench.analysis import analyse, pooled_seeds
from lerobot_focal.bench.collect import collect, read_attempts, report_curves
from lerobot_focal.bench.plots import plot_attention, pyplot
from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.render import rollout_curve_section, write_report
from lerobot_focal.bench.tables import attention_table, offline_table, seed_table, shift_table
from lerobot_focal.errors import UserError

__all__ = [
    "attention_table",
    "check_report_target",
    "offline_table",
    "plot_attention",
    "pooled_seeds",
    "pyplot",
    "report_curves",
    "rollout_curve_section",
    "seed_table",
    "shift_table",
    "write_results",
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

    `offline` is `offline.json` ({task: {run label: curve}}), `offline_shift` `offline_shift.json`
    ({task: {run label: {scene: curve}}}); results.json keys both by gym id. `included`
    (`load_included_reports`) fills in what the work dir lacks from reports of earlier runs of the preset;
    `status` is then `merged_status`. It replaces what `out` holds: callers check it first with
    `check_report_target`.
    """
    out.mkdir(parents=True, exist_ok=True)
    results = collect(
        preset,
        work,
        status=status,
        measurements=measurements,
        offline=offline,
        offline_shift=offline_shift,
        pending=pending,
        included=included,
    )
    results.attempts = read_attempts(out)
    analysis = analyse(
        preset, results, allow_mixed_provenance=allow_mixed_provenance, attempts=results.attempts
    )
    return write_report(preset, results, analysis, out, command=command)
