"""`lerobot-focal-bench --plan`: a campaign before it runs - its runs, checkpoints, episodes and
pre-registered comparisons, and what it costs in core-hours from measured stage times.

Each stage declares what its time scales with (`Stage.rate_key`, `Stage.units`: a training's steps, an
evaluation's episodes, the checkpoints an offline stage scores). The seconds per unit of a key are measured
from finished stages in status.json files (the work dir's own, or another work dir's given with
`--timings`); a key with no finished stage takes the slowest measured rate of its kind (marked assumed).
"""

import json
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from lerobot_focal.bench.presets import BenchPreset, Run, contender_of
from lerobot_focal.bench.run.scheduler import Stage
from lerobot_focal.constants import TASK_IDS


def measured_rates(
    stages: list[Stage], statuses: list[dict], cpu: str | None = None
) -> dict[str, tuple[float, int, bool]]:
    """rate key -> (seconds per unit, stages measured, whether all were timed on `cpu`) from the finished
    stages of `statuses` that are among `stages` (by name) and recorded their seconds. A key with stages
    timed on `cpu` takes those alone: a campaign that moved machines is planned at today's speed. A stage
    that several statuses hold with the same seconds (a work dir and the report written from it) counts
    once. A stage of another task, training scene or seed counts for the same stage of this plan's run of
    that contender when it recorded its units (the rate keys name neither task, scene nor seed: a
    contender's step or episode costs the same at a preset's sizes)."""
    by_name = {s.name: s for s in stages}
    by_pattern = {_rate_pattern(s.name): s for s in stages}
    seen: set[tuple[str, float]] = set()
    # (rate key, timed on `cpu`) -> (seconds, units) of each stage
    timed: dict[tuple[str, bool], list[tuple[float, float]]] = defaultdict(list)
    for status in statuses:
        for name, entry in status.items():
            stage = by_name.get(name)
            if stage is None and "units" in entry:
                stage = by_pattern.get(_rate_pattern(name))
            if (
                stage is None
                or not stage.rate_key
                or entry.get("status") != "done"
                or not entry.get("seconds")
            ):
                continue
            # A stage records the units its seconds measured (a resumed one: its last invocation's; another
            # preset's: its own steps or episodes); a status written before that, the stage's here.
            done_units = entry.get("units", stage.units)
            if not done_units or (name, entry["seconds"]) in seen:
                continue
            seen.add((name, entry["seconds"]))
            here = cpu is not None and entry.get("cpu") == cpu
            timed[stage.rate_key, here].append((entry["seconds"], done_units))
    rates = {}
    for key in {key for key, _ in timed}:
        here = (key, True) in timed
        pairs = timed[key, here]
        rates[key] = (sum(s for s, _ in pairs) / sum(u for _, u in pairs), len(pairs), here)
    return rates


def _rate_pattern(stage_name: str) -> str:
    """A stage name with its task masked and its run label reduced to the contender, whose rate key it
    is ("train/act@background_color~seed2000/insertion" -> "train/act/*")."""
    return "/".join("*" if part in TASK_IDS else contender_of(part) for part in stage_name.split("/"))


REFERENCE_TIMINGS = Path(__file__).with_name("reference_timings.json")


def reference_statuses() -> list[dict]:
    """The committed reports' stage times (`reference_timings.json`, written by
    scripts/reference_timings.py), one status dict per report."""
    if not REFERENCE_TIMINGS.is_file():
        return []
    return list(json.loads(REFERENCE_TIMINGS.read_text()).values())


def plan_rates(
    stages: list[Stage],
    statuses: list[dict],
    cpu: str | None,
    speed_factor: Callable[[str], float | None] | None = None,
) -> dict[str, tuple]:
    """The rates `--plan` uses: those measured in `statuses` (the work dir's, `--timings`, included
    reports) first; for a key they lack, the committed reports' (`reference_statuses`), as they are when
    timed on this CPU, else scaled by `speed_factor(contender)` (this CPU's seconds per step over the
    reports', `calibrate`; None: not scaled). Each entry: (seconds per unit, stages, timed here, how)."""
    own = measured_rates(stages, statuses, cpu)
    rates = {key: (*value, None) for key, value in own.items()}
    reference = measured_rates(stages, reference_statuses(), cpu)
    # Training keys first: their calibration gives the factor the other kinds fall back on.
    for key in sorted(reference, key=lambda k: not k.startswith("train:")):
        rate, count, here = reference[key]
        if key in rates:
            continue
        if here:
            rates[key] = (rate, count, here, f"from {count} stage(s) of the committed reports, on this CPU")
            continue
        contender = key.partition(":")[2]
        factor = speed_factor(contender) if speed_factor else None
        if factor is None:
            how = f"from {count} stage(s) of the committed reports on other CPUs, not calibrated"
            rates[key] = (rate, count, here, how)
        else:
            how = (
                f"from {count} stage(s) of the committed reports on other CPUs, x{factor:.2f} by calibration"
            )
            rates[key] = (rate * factor, count, here, how)
    return rates


def stage_rate(key: str, rates: dict[str, tuple]) -> tuple[float | None, str]:
    """(seconds per unit, how it was known) for `key`: measured, else the slowest of its kind."""
    if key in rates:
        rate, count, here, *how = rates[key]
        if how and how[0]:
            return rate, how[0]
        where = "on this CPU" if here else "on other or unrecorded CPUs"
        return rate, f"measured on {count} stage(s) {where}"
    kind = key.partition(":")[0]
    same_kind = [rate for k, (rate, *_) in rates.items() if k.partition(":")[0] == kind]
    if same_kind:
        return max(same_kind), "assumed: the slowest measured of its kind"
    return None, "unknown: no finished stage of its kind"


def describe_plan(
    preset: BenchPreset, runs: list[Run], stages: list[Stage], rates: dict, processes: int = 2
) -> str:
    """The plan as Markdown: runs, evaluation design, comparisons, and the cost table."""
    lines = [f"# Plan of preset `{preset.name}`: {preset.description}", ""]
    by_contender: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        by_contender[run.contender].append(run)
    lines += [
        "## Runs",
        "",
        "| contender | seeds | training scenes | steps | runs |",
        "|---|---|---|---|---|",
    ]
    for contender, its in by_contender.items():
        seeds = sorted({r.seed for r in its})
        scenes = sorted({r.train_scene for r in its}, key=lambda s: s != "normal")
        steps = sorted({preset.train_steps(r) for r in its})
        lines.append(
            f"| {contender} | {', '.join(map(str, seeds))} | {', '.join(scenes)} | "
            f"{', '.join(map(str, steps))} | {len(its)} |"
        )
    lines += [
        "",
        f"{len(runs)} runs on {preset.num_demos} demos per training scene at {preset.height}x{preset.width}, "
        f"batch {preset.batch_size}.",
        "",
        "## Evaluation",
        "",
        f"- Primary cells (a run in its training scene): checkpoints {list(preset.eval_steps())} x "
        f"{preset.eval_episodes} episodes, environment seeds from 100000 for every contender.",
        f"- Secondary cells (a normal-trained run in another scene): checkpoint {preset.steps} x "
        f"{preset.eval_episodes} episodes in each of "
        f"{[s for s in preset.eval_scenes if s != 'normal']}.",
    ]
    if preset.rollout_curve_steps:
        curves = [r.label for r in runs if preset.curve_steps(r)]
        lines.append(
            f"- Rollout curve (a diagnostic): {curves} at steps {list(preset.rollout_curve_steps)} x "
            f"{preset.rollout_curve_episodes} normal-scene episodes."
        )
    episodes = sum(s.units for s in stages if s.rate_key.startswith("eval:"))
    lines += [f"- {int(episodes)} evaluation episodes in all.", ""]
    if preset.comparisons:
        lines += [
            "## Pre-registered comparisons (Holm-adjusted together; everything else is exploratory)",
            "",
            "| paper row | policy | rival | trained on | rolled out in | phase |",
            "|---|---|---|---|---|---|",
        ]
        for c in preset.comparisons:
            lines.append(
                f"| {c.row} | {c.policy} | {c.rival} | {c.train_scene} | {c.scene} | {c.phase or 'last'} |"
            )
        lines += ["", *_power_lines(preset), ""]
    lines += _cost_table(stages, rates, processes)
    return "\n".join(lines) + "\n"


def describe_jobs(stages: list[Stage], executor) -> str:
    """The jobs of the stages not yet done, by kind, with what each asks of the cluster (`executor`)."""
    pending = [s for s in stages if not s.done()]
    lines = [
        "",
        f"## Jobs ({len(pending)} of {len(stages)} stages still to run, one job each)",
        "",
        "| stage kind | jobs | each job requests |",
        "|---|---|---|",
    ]
    for kind in dict.fromkeys(s.kind for s in pending):
        its = [s for s in pending if s.kind == kind]
        lines.append(f"| {kind} | {len(its)} | {executor.describe(its[0])} |")
    lines += [
        "",
        f"At most {executor.slots} jobs are queued or running at once; an evaluation or scoring job is "
        "submitted once the checkpoint it needs exists.",
    ]
    return "\n".join(lines) + "\n"


def _power_lines(preset: BenchPreset) -> list[str]:
    """What the design can resolve: the smallest difference the seed-level test detects in 80% of
    simulated campaigns at Holm's strictest level, against the paper's differences."""
    from lerobot_focal.bench.report.analyse.protocol import detectable_difference
    from lerobot_focal.bench.report.analyse.rates import ALPHA

    seeds = len(preset.seeds)
    episodes = preset.eval_checkpoints * preset.eval_episodes
    alpha = ALPHA / len(preset.comparisons)
    detectable = detectable_difference(seeds, episodes, seed_sd_points=preset.seed_sd_points, alpha=alpha)
    design = (
        f"{seeds} paired seeds x {preset.eval_checkpoints} checkpoints x {preset.eval_episodes} episodes, "
        f"a between-seed SD of {preset.seed_sd_points:g} points, paired t at {alpha:.4g} "
        f"({ALPHA} / {len(preset.comparisons)} comparisons, Holm's strictest step), power 0.8"
    )
    if detectable is None:
        lines = [f"**Detectable difference: none up to 100 points** ({design}): add seeds."]
    else:
        lines = [f"**Detectable difference: {detectable:g} points** ({design})."]
    too_small = [
        f"{c.row} ({c.paper[0] - c.paper[1]:+g})"
        for c in preset.comparisons
        if c.paper and (detectable is None or abs(c.paper[0] - c.paper[1]) < detectable)
    ]
    if too_small:
        lines += [
            "",
            f"The paper's difference is below it, so this design cannot confirm it: {', '.join(too_small)}.",
        ]
    return lines


def _cost_table(stages: list[Stage], rates: dict, processes: int) -> list[str]:
    rows: dict[str, dict] = {}
    unknown: set[str] = set()
    notes: dict[str, str] = {}
    for stage in stages:
        row = rows.setdefault(
            stage.name.partition("/")[0],
            {"stages": 0, "todo": 0, "all_s": 0.0, "todo_s": 0.0, "unknown": False},
        )
        done = stage.done()
        row["stages"] += 1
        row["todo"] += not done
        rate, how = stage_rate(stage.rate_key, rates) if stage.rate_key else (0.0, "")
        if stage.rate_key:
            notes[stage.rate_key] = how if rate is None else f"{rate:.3g} s per unit, {how}"
        if rate is None:
            unknown.add(stage.rate_key)
            row["unknown"] = True
            continue
        row["all_s"] += rate * stage.units
        row["todo_s"] += 0 if done else rate * stage.units
    lines = [
        "## Cost",
        "",
        "| stages | planned | still to run | core-hours, all | core-hours, still to run |",
        "|---|---|---|---|---|",
    ]
    for kind, row in rows.items():
        mark = " + ?" if row["unknown"] else ""  # some of its stages have no measured time of their kind
        lines.append(
            f"| {kind} | {row['stages']} | {row['todo']} | {row['all_s'] / 3600:.2f}{mark} | "
            f"{row['todo_s'] / 3600:.2f}{mark} |"
        )
    total = sum(r["all_s"] for r in rows.values()) / 3600
    todo = sum(r["todo_s"] for r in rows.values()) / 3600
    lines += [
        f"| **total** | {sum(r['stages'] for r in rows.values())} | {sum(r['todo'] for r in rows.values())} | "
        f"**{total:.1f}** | **{todo:.1f}** |",
        "",
        f"{'At least' if unknown else 'About'} {todo / processes:.1f} h of wall time still to run with "
        f"{processes} processes, one core each{' (stages of unknown rate not counted)' if unknown else ''}.",
        "",
        "Rates (seconds per step, episode or checkpoint):",
        "",
    ]
    lines += [f"- `{key}`: {note}" for key, note in sorted(notes.items())]
    if unknown:
        lines += ["", f'Not in the totals ("+ ?": no measured time of their kind): {sorted(unknown)}.']
    return lines


def read_statuses(paths: list[Path]) -> list[dict]:
    """The stage statuses of the files that exist among `paths`: a work dir's status.json, or a report's
    results.json (its "status")."""
    statuses = [json.loads(p.read_text()) for p in paths if p.is_file()]
    return [s["status"] if isinstance(s.get("status"), dict) and "preset" in s else s for s in statuses]


def speed_factors(preset: BenchPreset, stages: list[Stage]) -> Callable[[str], float | None]:
    """`plan_rates`' speed factor: for a contender, this CPU's seconds per training step
    (`calibrate.seconds_per_step`, timed once, on first use) over the committed reports' (the mean over
    their training stages of it); for a non-contender key (recording, views, measurements), the median of
    the contenders' factors measured so far, or None before any."""
    from lerobot_focal.bench.contenders import known_contenders
    from lerobot_focal.bench.run.calibrate import seconds_per_step

    reference = measured_rates(stages, reference_statuses())
    contenders = known_contenders()
    factors: dict[str, float | None] = {}

    def factor(name: str) -> float | None:
        if name not in factors:
            train = reference.get(f"train:{name}")
            factors[name] = (
                seconds_per_step(contenders[name], preset) / train[0]
                if name in contenders and train is not None
                else None
            )
        if factors[name] is None and name not in contenders:
            measured = sorted(f for f in factors.values() if f is not None)
            return measured[len(measured) // 2] if measured else None
        return factors[name]

    return factor
