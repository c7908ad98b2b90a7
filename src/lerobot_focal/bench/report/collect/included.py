"""Reports of earlier runs of a preset read to continue them from a new work dir (`--include-report`).

A committed report outlives its work dir. A new work dir continues it: the runs the report finished are
neither trained nor evaluated again (`bench.run.continued.continued_runs`), and their results join the new
report. For that the report keeps every evaluated episode, not only rates: results.json's "episodes"
holds each episode's highest reward, checkpoint and environment seed per run, task and scene, in the
three pools the analysis reads (all evaluated checkpoints, the budget checkpoint alone, each robustness
severity). The protocol's cells, comparisons and robustness curves are then computed over the work dir's
episodes and the report's together, exactly as if one work dir had run everything. A report without
episode records cannot be continued: nothing is rebuilt from phase counts.

One training of a run label only: a run with any stage in the work dir takes nothing from a report, and
among reports the first that has a run gives all of it.
"""

import json
from pathlib import Path

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.constants import task_name
from lerobot_focal.errors import UserError

# The layout of results.json this version writes and reads (docs/benchmarks/README.md): version 2 keys
# "offline", "offline_shift" and "offline_seeds" by gym id whatever the number of tasks.
SCHEMA_VERSION = 2


def curve_contender_of(results: dict) -> str:
    """The contender whose curve a results.json holds under "rollout_curve" (reports written before the
    field existed drew it from LeRobot's `act`; studies/pooled_rollout_curves.py reads those)."""
    return results.get("rollout_curve_contender", "act")


def report_curves_of(results: dict) -> dict[str, dict[str, list[dict]]]:
    """{policy: {task: [{"step", "counts": {phase: {"successes", "episodes"}}}]}} of the rollout curves a
    results.json holds (`rollout_curve`, `rollout_curve_compared`), the rates reduced to their counts as
    the work dir's curves are collected (`collected.read_rollout_curves`)."""
    curves = {curve_contender_of(results): results.get("rollout_curve") or {}}
    curves.update(results.get("rollout_curve_compared", {}))
    return {
        policy: {
            task: [
                {
                    "step": point["step"],
                    "counts": {
                        name: {"successes": rate["successes"], "episodes": rate["episodes"]}
                        for name, rate in point["rates"].items()
                    },
                }
                for point in points
            ]
            for task, points in curve.items()
        }
        for policy, curve in curves.items()
        if curve
    }


def _by_task_name(report: dict, key: str) -> dict:
    """A report's held-out curves `report[key]` ("offline" or "offline_shift") by short task name, as
    offline.json holds them (results.json keys them by gym id)."""
    return {task_name(gym_id): curves for gym_id, curves in report.get(key, {}).items()}


def load_included_reports(paths: list[Path], preset: BenchPreset) -> list[dict]:
    """The results.json of earlier runs of `preset` (each a report folder or its results.json), with their
    path under "path", for a report that continues them from another work dir (`--include-report`)."""
    included = []
    for given in paths:
        path = given / "results.json" if given.is_dir() else given
        if not path.is_file():
            raise UserError(
                f"--include-report {given}: expected a report folder or its results.json; found none."
            )
        try:
            results = json.loads(path.read_text())
            found = results["preset"]
        except (json.JSONDecodeError, KeyError, TypeError) as error:
            raise UserError(
                f"--include-report {path} is not a benchmark results.json ({error}); expected the JSON object "
                "lerobot-focal-bench writes."
            ) from error
        if found != preset.name:
            raise UserError(
                f"--include-report {path} is a report of preset {found!r}; expected one of {preset.name!r} "
                "(only the same demonstrations, budget and seeds can share a table)."
            )
        included.append({**results, "path": str(path)})
    return included


def merged_status(status: dict, included: list[dict]) -> dict:
    """The work dir's stage status with the stages finished in `included` reports that it has not finished,
    each marked with the report it first came from ("from", kept when that report had it from an older one)
    and the included report that gives it here ("given_by"); earlier reports first, the work dir wins."""
    merged = dict(status)
    for report in included:
        for name, stage in report.get("status", {}).items():
            if stage.get("status") == "done" and merged.get(name, {}).get("status") != "done":
                merged[name] = {
                    **stage,
                    "from": stage.get("from", report["path"]),
                    "given_by": report["path"],
                }
    return merged


def rebuilt_runs(report: dict) -> set[str]:
    """The runs whose episodes an earlier version rebuilt from phase counts, as a report names them
    ("rebuilt_runs")."""
    return set(report.get("episodes", {}).get("rebuilt_runs", []))


def read_episodes(report: dict) -> dict:
    """A report's "episodes" (`render.record.episodes_record`'s layout). A report written before it held
    them (and before `SCHEMA_VERSION` 2) cannot be continued: its episodes are not rebuilt from its phase
    counts."""
    if "episodes" not in report or report.get("schema_version", 1) < SCHEMA_VERSION:
        raise UserError(
            f"--include-report {report['path']} holds no episode records (it was written before reports "
            "kept them), so its runs cannot join another work dir's analysis. Continue from a report "
            "written by this version, or rerun those runs."
        )
    return report["episodes"]


def _as_rewards(rows: list[dict], labels: set[str]) -> dict[tuple[str, str, str], list[float]]:
    return {(r["run"], r["task"], r["scene"]): list(r["max_rewards"]) for r in rows if r["run"] in labels}


def _as_meta(rows: list[dict], labels: set[str]) -> dict[tuple[str, str, str], list[dict]]:
    """The rows' per-episode {"checkpoint", "env_seed"} (None where a row does not record them)."""
    meta = {}
    for r in rows:
        if r["run"] in labels:
            n = len(r["max_rewards"])
            checkpoints, seeds = r.get("checkpoints") or [None] * n, r.get("env_seeds") or [None] * n
            meta[(r["run"], r["task"], r["scene"])] = [
                {"checkpoint": c, "env_seed": e} for c, e in zip(checkpoints, seeds, strict=True)
            ]
    return meta


def merge_included(
    included: list[dict],
    own_runs: set[str],
    *,
    rollout_curves: dict,
    measurements: dict,
    offline: dict,
    offline_shift: dict,
    episodes: tuple[dict, dict, dict[float, dict]],
    meta: tuple[dict, dict, dict[float, dict]],
    provenance: dict,
) -> dict[str, set[str]]:
    """Fill in, in place, the runs the work dir does not have from the `included` reports: their rollout
    curves (`report_curves_of`) and held-out curves, costs (marked with the report they were measured in), episodes
    (`episodes`: the work dir's (all checkpoints, budget, {severity: rewards}) pools), provenance (marked
    "from") and, for focal_cvae's normal run, the attention episodes. A run (label) with any stage in the
    work dir (`own_runs`) takes nothing from a report, so no table mixes two trainings of one label;
    among reports, the first that has a run gives all of it. Returns each report path's runs taken."""

    pooled, budget, by_severity = episodes
    pooled_meta, budget_meta, severity_meta = meta
    taken = set(own_runs)
    taken_from: dict[str, set[str]] = {}
    for report in included:
        held_episodes = read_episodes(report)
        theirs = {r["policy"] for r in report.get("phase_success", [])}
        curves = report_curves_of(report)
        held = report.get("measurements", {})
        held_offline, held_shift = _by_task_name(report, "offline"), _by_task_name(report, "offline_shift")
        theirs |= set(curves) | set(held.get("cost", {}))
        theirs |= {label for by_label in (*held_offline.values(), *held_shift.values()) for label in by_label}
        theirs |= {e["run"] for e in held_episodes["checkpoints"]}
        new = theirs - taken
        rollout_curves.update({p: c for p, c in curves.items() if p in new})
        for mine, held_curves in ((offline, held_offline), (offline_shift, held_shift)):
            for task, by_label in held_curves.items():
                mine.setdefault(task, {}).update({k: v for k, v in by_label.items() if k in new})
        for contender, cost in held.get("cost", {}).items():
            if contender in new:
                measurements["cost"][contender] = {
                    **cost,
                    "measured_in": cost.get("measured_in", report["path"]),
                }
        if "focal_cvae" in new:
            measurements["attention"] += held.get("attention", [])
        pooled.update(_as_rewards(held_episodes["checkpoints"], new))
        pooled_meta.update(_as_meta(held_episodes["checkpoints"], new))
        budget.update(_as_rewards(held_episodes["budget"], new))
        budget_meta.update(_as_meta(held_episodes["budget"], new))
        for severity, held_rows in held_episodes["severity"].items():
            by_severity.setdefault(float(severity), {}).update(_as_rewards(held_rows, new))
            severity_meta.setdefault(float(severity), {}).update(_as_meta(held_rows, new))
        for key, record in report.get("provenance", {}).items():
            if key.partition("/")[0] in new and record is not None:
                provenance[key] = {**record, "from": record.get("from", report["path"])}
        taken |= new
        if new:
            taken_from[report["path"]] = new
    return taken_from
