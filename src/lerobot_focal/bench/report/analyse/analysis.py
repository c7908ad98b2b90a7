"""Everything a report states about a work dir's collected results (`analyse` of a `Collected`):
protocol v2 per task (`protocol`), the per-run phase rows and their exploratory comparisons (`rates`,
`per_run`), the rollout curves and the held-out curves pooled over training seeds (`curves`) and the
provenance check. Pure functions of the collected data: nothing here reads a file or lays out a table.
"""

from dataclasses import dataclass, field

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.provenance import check_comparable
from lerobot_focal.bench.report.analyse.curves import RolloutCurves, analyse_rollout_curves, pooled_seeds
from lerobot_focal.bench.report.analyse.per_run import compare_with_rivals
from lerobot_focal.bench.report.analyse.protocol import (
    attempt_comparisons,
    protocol_cells,
    registered_comparisons,
    robustness_curves,
)
from lerobot_focal.bench.report.analyse.rates import phase_rows
from lerobot_focal.bench.report.collect.collected import Collected
from lerobot_focal.constants import TASK_IDS


@dataclass(frozen=True)
class Analysis:
    """What a report states about the collected results (`analyse`); task keys as `Collected`'s."""

    protocol: dict[str, dict]  # {gym id: {"cells", "comparisons", "robustness"}}, tasks with cells only
    rows: list[dict]  # phase rows, one per run and scene (`rates.phase_rows`), sorted
    run_comparisons: list[dict]  # per-run Fisher cells against each contender's rivals (exploratory)
    offline_seeds: dict[str, dict]  # {task: `pooled_seeds` of its held-out curves}
    rollout: RolloutCurves  # the rollout curves with rates, pooled, tested and the target step
    provenance_differences: list[str]  # `check_comparable`'s notes (only with mixed provenance allowed)
    attempts: list[dict] = field(default_factory=list)  # earlier attempts of runs trained again
    attempt_comparisons: dict[str, list[dict]] = field(
        default_factory=dict
    )  # {gym id: `attempt_comparisons`}


def analyse(
    preset: BenchPreset,
    results: Collected,
    *,
    allow_mixed_provenance: bool = False,
) -> Analysis:
    """Protocol v2 per task of `preset` (cells, pre-registered comparisons, robustness curves), the
    per-run rows and their exploratory comparisons, the curves and the provenance check of `results`.

    Raises UserError when the runs' provenance differs, unless `allow_mixed_provenance`.
    """
    provenance_notes = check_comparable(results.provenance, allow_mixed=allow_mixed_provenance)
    protocol = {
        TASK_IDS[task]: {
            "cells": protocol_cells(preset, results.rewards, TASK_IDS[task]),
            "comparisons": registered_comparisons(preset, results.rewards, TASK_IDS[task]),
            "robustness": robustness_curves(
                preset, results.budget_rewards, results.by_severity, TASK_IDS[task]
            ),
        }
        for task in preset.tasks
    }
    attempts = results.attempts
    attempt_entries = {
        TASK_IDS[task]: entries
        for task in preset.tasks
        if (entries := attempt_comparisons(preset, results.rewards, attempts, TASK_IDS[task]))
    }
    rows = phase_rows(results.counts)
    return Analysis(
        protocol={task: parts for task, parts in protocol.items() if parts["cells"]},
        rows=rows,
        run_comparisons=compare_with_rivals(rows),
        offline_seeds={task: pooled_seeds(curves) for task, curves in results.offline.items()},
        rollout=analyse_rollout_curves(results.rollout_curves, preset),
        provenance_differences=provenance_notes,
        attempts=list(attempts),
        attempt_comparisons=attempt_entries,
    )
