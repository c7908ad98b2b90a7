"""results.json of a report (`results_json`, the layout docs/benchmarks/README.md documents,
`SCHEMA_VERSION`) and its "episodes": every evaluated episode, so that a later work dir can continue the
report (`collect.included`).
"""

from collections import Counter
from collections.abc import Mapping

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.provenance import machine_description
from lerobot_focal.bench.report.analyse.analysis import Analysis
from lerobot_focal.bench.report.collect.collected import Collected
from lerobot_focal.bench.report.collect.evals import Rewards
from lerobot_focal.bench.report.collect.included import SCHEMA_VERSION
from lerobot_focal.constants import TASK_IDS

# What an earlier version's report says of the runs whose episodes it rebuilt from phase counts.
REBUILT = (
    "episode order, checkpoint split and environment seeds (rebuilt from phase counts by an earlier version)"
)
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
    recorded; the report adds the run's training "attempt"): over all evaluated checkpoints of each run
    ("checkpoints"), its budget checkpoint alone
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


def results_json(preset: BenchPreset, results: Collected, analysis: Analysis, *, command: str) -> dict:
    """results.json's object (docs/benchmarks/README.md describes every key)."""
    rollout = analysis.rollout
    return {
        "schema_version": SCHEMA_VERSION,
        "preset": preset.name,
        "command": command,
        "machine": machine_description(),
        "stage_seconds": stage_seconds(results.status),
        "protocol": analysis.protocol,
        "phase_success": analysis.rows,
        "comparisons": analysis.run_comparisons,
        "rollout_curve_contender": preset.rollout_curve_contender,
        "rollout_curve": rollout.curves.get(rollout.contender, {}),
        "rollout_curve_compared": {p: c for p, c in rollout.curves.items() if p != rollout.contender},
        "rollout_curve_pooled": rollout.pooled,
        "budget": preset.steps,  # declared by the preset; the curve below only describes
        "convergence_budget": preset.convergence_steps,  # the final-success claim's budget, or None
        "curve_target_step": rollout.target_step,
        "measurements": results.measurements,
        "offline": {TASK_IDS[task]: curves for task, curves in results.offline.items()},
        "offline_shift": {TASK_IDS[task]: curves for task, curves in results.offline_shift.items()},
        "offline_seeds": {TASK_IDS[task]: pooled for task, pooled in analysis.offline_seeds.items()},
        "status": results.status,
        "pending": list(results.pending),
        "included_reports": [r["path"] for r in results.included],
        "provenance": results.provenance,
        "provenance_differences": analysis.provenance_differences,
        "episodes": episodes(results),
        "incomplete_records": incomplete_records(episodes(results)),
        "attempt_rule": preset.attempt_rule,
        "attempts": analysis.attempts,
        "attempt_comparisons": analysis.attempt_comparisons,
    }


def episodes(results: Collected) -> dict:
    """results.json's "episodes" (`episodes_record`), with the runs an included report marks as rebuilt
    by an earlier version ("rebuilt_runs"), so that a continued report still says so."""
    record = episodes_record(results.rewards, results.budget_rewards, results.by_severity, results.meta)
    # Each row's training attempt: 1 + the earlier attempts of its run that attempts.json lists.
    earlier = Counter(a["run"] for a in results.attempts)
    for pool in (record["checkpoints"], record["budget"], *record["severity"].values()):
        for row in pool:
            row["attempt"] = 1 + earlier[row["run"]]
    return {**record, **({"rebuilt_runs": results.rebuilt} if results.rebuilt else {})}


def stage_seconds(status: dict) -> float:
    """The time of every stage, summed across invocations (and included reports)."""
    return sum(s.get("seconds", 0) for s in status.values())
