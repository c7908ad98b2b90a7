"""Continuing a benchmark report from another work dir (`lerobot-focal-bench --include-report`).

A committed report outlives its work dir. A new work dir continues it: the runs the report finished are
neither trained nor evaluated again (`continued_runs`), and their results join the new report. For that
the report keeps every evaluated episode, not only rates: results.json's "episodes"
(`episodes_record`) holds each episode's highest reward, checkpoint and environment seed per run, task
and scene, in the three pools the
analysis reads (all evaluated checkpoints, the budget checkpoint alone, each robustness severity). The
protocol's cells, comparisons and robustness curves are then computed over the work dir's episodes and
the report's together, exactly as if one work dir had run everything.

Each episode's record is complete when it also names its checkpoint and its environment seed
(`episodes_record`); `incomplete_records` names the runs whose records lack either. A report written
before it kept episodes cannot be continued: nothing is rebuilt from phase counts.

Either layout of results.json is read (`SCHEMA_VERSION`): the held-out curves of a report written before
it are unwrapped for a one-task preset (`offline_by_task`).

One training of a run label only: a run with any stage in the work dir takes nothing from a report, and
among reports the first that has a run gives all of it.
"""

import json
from collections.abc import Mapping
from pathlib import Path

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.report import Rewards
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.constants import task_name
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.errors import UserError

# The stage kinds that roll a run out; a report that finished all of them for a run finished the run.
ROLLOUT_STAGE_KINDS = ("train", "eval", "curve", "eval-severity")
# Every stage kind named after the run it belongs to ("<kind>/<run label>/...").
RUN_STAGE_KINDS = (*ROLLOUT_STAGE_KINDS, "offline", "offline-shift")
# What an earlier version's report says of the runs whose episodes it rebuilt from phase counts.
REBUILT = (
    "episode order, checkpoint split and environment seeds (rebuilt from phase counts by an earlier version)"
)
# results.json's layout (docs/benchmarks/README.md). Version 2 keys "offline", "offline_shift" and
# "offline_seeds" by gym id whatever the number of tasks; a report without "schema_version" holds them
# unwrapped for a one-task preset and by short task name for several.
SCHEMA_VERSION = 2


def curve_contender_of(results: dict) -> str:
    """The contender whose curve a results.json holds under "rollout_curve" (reports written before the
    field existed drew it from LeRobot's `act`)."""
    return results.get("rollout_curve_contender", "act")


def offline_by_task(report: dict, key: str, preset: BenchPreset) -> dict:
    """A report's held-out curves `report[key]` ("offline" or "offline_shift") by short task name, as
    offline.json holds them, from either layout of results.json (`SCHEMA_VERSION`)."""
    held = report.get(key, {})
    if report.get("schema_version", 1) >= 2:
        return {task_name(gym_id): curves for gym_id, curves in held.items()}
    return held if len(preset.tasks) > 1 else {preset.tasks[0]: held} if held else {}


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


def run_label_of(stage_name: str) -> str | None:
    """The run a stage belongs to ("eval/focal_cvae~seed2000/transfer_cube/dim" -> "focal_cvae~seed2000"),
    None for stages shared by runs (recordings, dataset views, measurements)."""
    kind, _, rest = stage_name.partition("/")
    return rest.partition("/")[0] if kind in RUN_STAGE_KINDS and rest else None


def continued_runs(bench: Benchmark, included: list[dict]) -> set[str]:
    """Labels of the runs of `bench` that an included report finished and the work dir has not started:
    every rollout stage of the run that `bench` plans (its training and every evaluation) is done in one
    report, and the work dir has neither a stage status nor a training folder of it. These runs are not
    run again; their held-out scoring (offline stages) needs their checkpoints, so a report that lacks
    it goes without."""
    if not included:
        return set()
    own = {label for name in bench.status if (label := run_label_of(name)) is not None}
    own |= {run.label for run in bench.runs if bench.train_dir(run).exists()}
    planned: dict[str, set[str]] = {}
    for stage in bench.plan():
        if stage.name.partition("/")[0] in ROLLOUT_STAGE_KINDS and (label := run_label_of(stage.name)):
            planned.setdefault(label, set()).add(stage.name)
    finished = [{n for n, s in r.get("status", {}).items() if s.get("status") == "done"} for r in included]
    return {
        label
        for label, names in planned.items()
        if label not in own and any(names <= done for done in finished)
    }


# What a complete episode record holds besides its highest reward (`episodes_record`).
RECORD_FIELDS = ("checkpoints", "env_seeds")


def episodes_record(
    pooled: Rewards,
    budget: Rewards,
    by_severity: Mapping[float, Rewards],
    meta: tuple[dict, dict, Mapping[float, dict]],
) -> dict:
    """results.json's "episodes": every evaluated episode, as rows of {"run", "task", "scene",
    "max_rewards", "checkpoints", "env_seeds"} (lists in episode order; an entry None where it was not
    recorded; the report adds the run's training "attempt"): over all evaluated checkpoints of each run ("checkpoints"), its budget checkpoint alone
    ("budget") and at each robustness severity ("severity": {"0.5": [...]}). `meta` holds each pool's
    per-episode {"checkpoint", "env_seed"} (`Collected.meta`)."""
    pooled_meta, budget_meta, severity_meta = meta

    def rows(rewards: Rewards, metas: dict) -> list[dict]:
        out = []
        for key, episodes in sorted(rewards.items()):
            label, task, scene = key
            known = metas.get(key) or [{"checkpoint": None, "env_seed": None}] * len(episodes)
            out.append(
                {
                    "run": label,
                    "task": task,
                    "scene": scene,
                    "max_rewards": [float(r) for r in episodes],
                    "checkpoints": [m["checkpoint"] for m in known],
                    "env_seeds": [m["env_seed"] for m in known],
                }
            )
        return out

    return {
        "checkpoints": rows(pooled, pooled_meta),
        "budget": rows(budget, budget_meta),
        "severity": {
            f"{severity:g}": rows(rewards, severity_meta.get(severity, {}))
            for severity, rewards in sorted(by_severity.items())
        },
    }


def incomplete_records(episodes: dict) -> dict[str, list[str]]:
    """Run label -> what its episode records lack ("checkpoints", "env_seeds", or REBUILT for the runs
    an earlier version rebuilt, which "rebuilt_runs" names), over every pool of a results.json
    "episodes"; runs with complete records are absent."""
    lacking: dict[str, set[str]] = {label: {REBUILT} for label in episodes.get("rebuilt_runs", [])}
    pools = [episodes.get("checkpoints", []), episodes.get("budget", [])]
    pools += list(episodes.get("severity", {}).values())
    for row in (r for pool in pools for r in pool):
        for field in RECORD_FIELDS:
            values = row.get(field)
            if values is None or any(v is None for v in values):
                lacking.setdefault(row["run"], set()).add(field)
    return {label: sorted(fields) for label, fields in sorted(lacking.items())}


def rebuilt_runs(report: dict) -> set[str]:
    """The runs whose episodes an earlier version rebuilt from phase counts, as a report names them
    ("rebuilt_runs", or "reconstructed_runs" in reports of that version)."""
    held = report.get("episodes", {})
    return set(held.get("rebuilt_runs", held.get("reconstructed_runs", [])))


def read_episodes(report: dict) -> dict:
    """A report's "episodes" (`episodes_record`'s layout). A report written before it held them cannot
    be continued: its episodes are not rebuilt from its phase counts."""
    if "episodes" not in report:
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
    preset: BenchPreset,
    included: list[dict],
    own_runs: set[str],
    *,
    rows: list[dict],
    rollout_curves: dict,
    measurements: dict,
    offline: dict,
    offline_shift: dict,
    episodes: tuple[dict, dict, dict[float, dict]],
    meta: tuple[dict, dict, dict[float, dict]],
    provenance: dict,
) -> dict[str, set[str]]:
    """Fill in, in place, the runs the work dir does not have from the `included` reports: their phase
    rows, rollout and held-out curves, costs (marked with the report they were measured in), episodes
    (`episodes`: the work dir's (all checkpoints, budget, {severity: rewards}) pools), provenance (marked
    "from") and, for focal_cvae's normal run, the attention episodes. A run (label) with any stage in the
    work dir (`own_runs`) takes nothing from a report, so no table mixes two trainings of one label;
    among reports, the first that has a run gives all of it. Returns each report path's runs taken."""

    pooled, budget, by_severity = episodes
    pooled_meta, budget_meta, severity_meta = meta
    taken = set(own_runs)
    taken_from: dict[str, set[str]] = {}
    for report in included:
        theirs = {r["policy"] for r in report.get("phase_success", [])}
        curves = {curve_contender_of(report): report.get("rollout_curve") or {}}
        curves.update(report.get("rollout_curve_compared", {}))
        held = report.get("measurements", {})
        held_offline, held_shift = (
            offline_by_task(report, "offline", preset),
            offline_by_task(report, "offline_shift", preset),
        )
        held_episodes = read_episodes(report)
        theirs |= {p for p, c in curves.items() if c} | set(held.get("cost", {}))
        theirs |= {label for by_label in (*held_offline.values(), *held_shift.values()) for label in by_label}
        theirs |= {e["run"] for e in held_episodes["checkpoints"]}
        new = theirs - taken
        rows += [r for r in report.get("phase_success", []) if r["policy"] in new]
        rollout_curves.update({p: c for p, c in curves.items() if c and p in new})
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
    rows.sort(key=lambda r: (r["policy"], SCENES.index(r["scene"])))
    return taken_from
