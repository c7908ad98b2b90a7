"""The benchmark report's entry points: `write_report` (results.md, results.json and plots of a work dir:
collect, analyse, render) and `check_report_target` (never replace a report by an emptier one).
"""

import json
from pathlib import Path

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.report.analyse.analysis import analyse
from lerobot_focal.bench.report.collect.collected import collect
from lerobot_focal.bench.report.render.markdown import render_report
from lerobot_focal.errors import UserError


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


def write_report(
    preset: BenchPreset,
    work: Path,
    out: Path,
    *,
    command: str,
    included: list[dict] | None = None,
    pending: list[str] | None = None,
    allow_mixed_provenance: bool = False,
) -> Path:
    """Write results.md, results.json and the plots of work dir `work` to `out`; returns the Markdown path.

    `included` (`load_included_reports`) fills in what the work dir lacks from reports of earlier runs of
    the preset; `pending` names the stages not run yet. It replaces what `out` holds: callers check it
    first with `check_report_target`.
    """
    out.mkdir(parents=True, exist_ok=True)
    results = collect(preset, work, report_dir=out, included=included, pending=pending)
    analysis = analyse(preset, results, allow_mixed_provenance=allow_mixed_provenance)
    return render_report(preset, results, analysis, out, command=command)
