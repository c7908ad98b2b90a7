"""A benchmark's work dir read into one typed object (`collect` -> `Collected`), before any analysis.

What it reads: the work dir's status.json, measurements.json, offline.json and offline_shift.json, the
finished evaluation folders (`eval/<label>/<task>/<scene>`, every checkpoint under
`eval-checkpoints/<step>/...`, each robustness severity under `eval-severity/<severity>/...`), the rollout
curves (`curve/<step>/...`, as phase counts), each trained run's `provenance.json`, and the earlier
training attempts beside the report (`attempts.json`). Reports of earlier runs of the preset
(`--include-report`) fill in the runs the work dir lacks (`included.merge_included`). Nothing here
writes a file or computes a rate.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.provenance import read_provenance
from lerobot_focal.bench.report.collect.evals import (
    Counts,
    Rewards,
    collect_episode_meta,
    collect_rewards,
    count_phases,
    phase_counts,
)
from lerobot_focal.bench.report.collect.included import (
    merge_included,
    merged_status,
    rebuilt_runs,
    report_curves_of,
)
from lerobot_focal.bench.workdir import (
    EVAL_INFO,
    MEASUREMENTS_FILE,
    OFFLINE_FILE,
    OFFLINE_SHIFT_FILE,
    STATUS_FILE,
    run_label_of,
)
from lerobot_focal.constants import TASK_IDS
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS
from lerobot_focal.errors import UserError

CurveCounts = dict[str, dict[str, list[dict]]]  # {policy: {gym id: [{"step", "counts": {phase: counts}}]}}


@dataclass
class Collected:
    """Everything a report is made of, the work dir's and the included reports' together.

    Task keys: `offline`, `offline_shift` and `provenance` by short task name ("transfer_cube", as
    offline.json and the stage names), every other task key by gym id ("AlohaTransferCube-v0", as the
    eval folders).
    """

    finished: list[Path]  # the work dir's finished evaluation folders (<...>/<label>/<task>/<scene>)
    rewards: Rewards  # (run label, task, scene) -> highest reward per episode, all evaluated checkpoints
    budget_rewards: Rewards  # the same at each run's budget checkpoint alone
    by_severity: dict[float, Rewards]  # the same per robustness severity
    rollout_curves: CurveCounts  # phase counts per curve step (`read_rollout_curves`)
    offline: dict[str, dict[str, dict]]  # {task: {run label: held-out curve}}
    offline_shift: dict[str, dict[str, dict[str, dict]]]  # {task: {run label: {scene: curve}}}
    measurements: dict  # {"cost": {contender: cost}, "attention": [episodes], ...}
    provenance: dict[str, dict | None]  # "<run label>/<task>" -> provenance.json (None: none written)
    status: dict[str, dict]  # stage name -> its status (stages taken from a report carry "from")
    pending: list[str]  # stages not run yet
    included: list[dict]  # the included reports (`load_included_reports`)
    taken_from: dict[str, set[str]]  # included report path -> the runs taken whole from it
    # Per episode of `rewards`, `budget_rewards` and each severity of `by_severity` (same keys, same
    # order): {"checkpoint", "env_seed"}, None where not recorded (`evals.episode_meta`).
    meta: tuple[dict, dict, dict[float, dict]] = ({}, {}, {})
    # The earlier training attempts of runs trained again (`read_attempts` of the report folder).
    attempts: list[dict] = field(default_factory=list)
    # The runs taken from included reports whose episodes an earlier version rebuilt from phase counts.
    rebuilt: list[str] = field(default_factory=list)
    # Each phase's successes and episodes per key of `rewards` (`evals.count_phases`): the per-run rows.
    counts: Counts = field(default_factory=dict)

    @property
    def from_reports(self) -> dict[str, int]:
        """Included report path -> how many finished stages the status takes from it ("given_by", set by
        `merged_status`; a stage's "from" may name the older report an included report took it from)."""
        counts = {r["path"]: 0 for r in self.included}
        for stage in self.status.values():
            if (giver := stage.get("given_by")) in counts:
                counts[giver] += 1
        return counts


def finished_evaluations(work: Path) -> list[Path]:
    """Finished evaluation folders only: <label>/<task>/<scene>/eval_info.json (not .partial or .failed-*
    folders), those of the budget checkpoint (eval/) then of every other evaluated checkpoint
    (eval-checkpoints/<step>/<label>/<task>/<scene>)."""
    return [
        p.parent
        for p in sorted((work / "eval").glob(f"*/*/*/{EVAL_INFO}"))
        + sorted((work / "eval-checkpoints").glob(f"*/*/*/*/{EVAL_INFO}"))
        if p.parent.name in SCENES
    ]


def curve_policies(preset: BenchPreset) -> list[str]:
    """The policies with a rollout curve: the curve contender, then the compared contenders
    (`BenchPreset.curve_steps`)."""
    return [preset.rollout_curve_contender, *preset.rollout_curve_compared]


def read_rollout_curves(work: Path, preset: BenchPreset) -> CurveCounts:
    """{policy: {gym task id: [{"step": s, "counts": {phase: {"successes", "episodes"}}}, ...] by step}}
    of the finished `curve/*` stages (folders `<work>/curve/<step>/<label>/<task>/normal`), for each of
    `curve_policies(preset)` that has a point (their normal-trained runs)."""
    policies = curve_policies(preset)
    curves: CurveCounts = {}
    for step_dir in sorted((work / "curve").glob("[0-9]*")):
        if not any(step_dir.glob(f"*/*/normal/{EVAL_INFO}")):
            continue
        rewards = collect_rewards([step_dir])
        order = sorted(rewards, key=lambda k: (k[0], SCENES.index(k[2]), list(TASKS).index(k[1])))
        for policy, task, scene in order:
            if policy in policies and (episodes := rewards[(policy, task, scene)]):
                points = curves.setdefault(policy, {}).setdefault(task, [])
                points.append({"step": int(step_dir.name), "counts": phase_counts(task, episodes)})
    return {
        policy: {task: sorted(points, key=lambda p: p["step"]) for task, points in curves[policy].items()}
        for policy in policies
        if policy in curves
    }


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def collect(
    preset: BenchPreset,
    work: Path,
    *,
    report_dir: Path | None = None,
    included: list[dict] | None = None,
    pending: list[str] | None = None,
) -> Collected:
    """The work dir `work` of `preset` and the `included` reports (`load_included_reports`) as one object.

    Reads the work dir's status.json (merged with the included reports' finished stages,
    `merged_status`), measurements.json, offline.json ({task: {run label: curve}}), offline_shift.json
    ({task: {run label: {scene: curve}}}), its evaluation and curve folders, and the earlier attempts in
    `report_dir` (`read_attempts`). `pending` names the stages not run yet.
    """
    included = included or []
    status = merged_status(_read_json(work / STATUS_FILE), included)
    measurements = _read_json(work / MEASUREMENTS_FILE)
    offline = {task: dict(curves) for task, curves in _read_json(work / OFFLINE_FILE).items() if curves}
    offline_shift = {task: dict(curves) for task, curves in _read_json(work / OFFLINE_SHIFT_FILE).items()}
    measurements = {**measurements, "cost": dict(measurements.get("cost", {}))}
    measurements["attention"] = list(measurements.get("attention", []))
    finished = finished_evaluations(work)
    # Every evaluated checkpoint of a run pools into "rewards".
    rewards = collect_rewards(finished) if finished else {}
    meta = collect_episode_meta(finished) if finished else {}
    # The robustness curve reads each run's budget checkpoint alone, at every severity.
    at_budget = [p for p in finished if (work / "eval") in p.parents]
    budget_rewards = collect_rewards(at_budget) if at_budget else {}
    budget_meta = collect_episode_meta(at_budget) if at_budget else {}
    by_severity, severity_meta = {}, {}
    for severity in preset.robustness_severities:
        folders = [
            f.parent for f in sorted((work / "eval-severity" / f"{severity:g}").glob(f"*/*/*/{EVAL_INFO}"))
        ]
        by_severity[severity] = collect_rewards(folders) if folders else {}
        severity_meta[severity] = collect_episode_meta(folders) if folders else {}
    rollout_curves = read_rollout_curves(work, preset)
    # A run is the work dir's if any of its stages ran here (a stage taken from a report carries "from").
    own_runs = {
        label for name, stage in status.items() if "from" not in stage and (label := run_label_of(name))
    }
    own_runs |= {label for label, _, _ in rewards} | set(rollout_curves) | set(measurements["cost"])
    own_runs |= {label for by_label in (*offline.values(), *offline_shift.values()) for label in by_label}
    # Every run trained in this work dir: its provenance.
    provenance = {
        f"{label}/{task}": read_provenance(train_dir)
        for task, gym_id in TASK_IDS.items()
        for label in sorted(own_runs)
        if (train_dir := work / "train" / label / gym_id).is_dir()
    }
    taken_from = merge_included(
        included,
        own_runs,
        rollout_curves=rollout_curves,
        measurements=measurements,
        offline=offline,
        offline_shift=offline_shift,
        episodes=(rewards, budget_rewards, by_severity),
        meta=(meta, budget_meta, severity_meta),
        provenance=provenance,
    )
    rebuilt = sorted(
        label for report in included for label in rebuilt_runs(report) & taken_from.get(report["path"], set())
    )
    return Collected(
        finished=finished,
        rewards=rewards,
        budget_rewards=budget_rewards,
        by_severity=by_severity,
        rollout_curves=rollout_curves,
        offline=offline,
        offline_shift=offline_shift,
        measurements=measurements,
        provenance=provenance,
        status=status,
        pending=list(pending or []),
        included=included,
        taken_from=taken_from,
        meta=(meta, budget_meta, severity_meta),
        attempts=read_attempts(report_dir) if report_dir is not None else [],
        rebuilt=rebuilt,
        counts=count_phases(rewards),
    )


ATTEMPTS_FILE = "attempts.json"
ATTEMPT_FIELDS = ("run", "task", "scene", "attempt", "status", "source", "checkpoints", "episodes", "phases")


def read_attempts(report_dir: Path) -> list[dict]:
    """The earlier training attempts of runs that were trained again (`attempts.json` beside a report's
    results.json), [] when there is none. Each: the run label, task (gym id) and scene it was rolled out
    in, its attempt number, what happened to it ("status"), where its numbers come from ("source"), the
    checkpoints it was rolled out at, its episode count and each phase's successes."""
    path = report_dir / ATTEMPTS_FILE
    if not path.is_file():
        return []
    try:
        attempts = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise UserError(f"{path} is not JSON ({error}).") from error
    for entry in attempts if isinstance(attempts, list) else [attempts]:
        missing = [f for f in ATTEMPT_FIELDS if f not in entry] if isinstance(entry, dict) else ATTEMPT_FIELDS
        if missing or not isinstance(attempts, list):
            raise UserError(
                f"{path} must be a list of earlier attempts, each with the fields {list(ATTEMPT_FIELDS)}. "
                f"Missing {list(missing)} in {entry!r}."
            )
    return attempts


def report_curves(reports: list[Path]) -> CurveCounts:
    """The rollout curves in several results.json files (`included.report_curves_of`), e.g. a second-seed
    pair trained in another work dir beside the first. A policy may have its curve in one report only, so
    that no curve is silently replaced by another's."""
    curves: dict[str, dict[str, list[dict]]] = {}
    origin: dict[str, Path] = {}
    for report in reports:
        for policy, curve in report_curves_of(json.loads(report.read_text())).items():
            if policy in curves:
                raise UserError(
                    f"Policy {policy!r} has a rollout curve in both {origin[policy]} and {report}: expected "
                    "each policy's curve in one report only (give the reports of disjoint runs)."
                )
            curves[policy], origin[policy] = curve, report
    return curves
