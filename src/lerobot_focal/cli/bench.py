"""`lerobot-focal-bench`: Focal-CVAE against LeRobot's ACT on the same demonstrations, in the scenes where
colour vision fails - the paper's Tables 2-7 and Fig. 5 from one command.

    lerobot-focal-bench --preset smoke                 # minutes: proves the pipeline, not the numbers
    lerobot-focal-bench --preset cpu                   # hours on a CPU, in resumable stages
    lerobot-focal-bench --preset gpu                   # the paper's full grid, for a machine with a GPU
    lerobot-focal-bench --preset cpu --contenders act focal_cvae --scenes normal dim
    lerobot-focal-bench --preset cpu --plan            # the campaign and its core-hours, running nothing

It records (or reuses) scripted RGB-D demonstrations with `lerobot-focal-record-sim`, trains every
contender with `lerobot-train`, evaluates each checkpoint with `lerobot-eval` on `aloha_rgbd` in every
requested scene, scores every saved checkpoint on held-out demonstrations (normalised action L1, with and
without depth: the learning curves), measures cost and the modality attention share, and writes `results.md`,
`results.json` and plots to `--output` (default `docs/benchmarks/<preset>`; for the smoke preset, whose
numbers mean nothing, `<work dir>/report`). Work files (datasets, checkpoints, eval folders, logs,
status.json) live in `--work-dir` (default `outputs/bench/<preset>`); started again with the same
arguments it resumes from what is finished. It refuses to write into a report folder whose results.json
holds finished stages that the work dir lacks (a committed report built elsewhere) unless told
`--overwrite-report`; `--include-report <that report>` continues it instead: the runs it finished are not
run again, and its episodes, curves and costs join the new work dir's in one analysis.
"""

import argparse
import logging
import os
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path

from lerobot_focal.video_backend import quiet_dataset_writing

quiet_dataset_writing()  # before `datasets` and the encoder load (the dataset views write videos)

from lerobot_focal.bench.contenders import PILOTS_ENV, known_contenders  # noqa: E402
from lerobot_focal.bench.plan import describe_jobs, describe_plan, plan_rates, read_statuses, speed_factors  # noqa: E402
from lerobot_focal.bench.presets import PRESETS, get_preset  # noqa: E402
from lerobot_focal.bench.report.collect.included import load_included_reports, merged_status  # noqa: E402
from lerobot_focal.bench.report.render.plots import pyplot  # noqa: E402
from lerobot_focal.bench.report.write import check_report_target, write_report  # noqa: E402
from lerobot_focal.bench.run.continued import continued_runs  # noqa: E402
from lerobot_focal.bench.run.runner import Benchmark, refuse_emulated_bf16  # noqa: E402
from lerobot_focal.bench.run.scheduler import (  # noqa: E402
    InProcess,
    LocalProcesses,
    SlurmExecutor,
    SlurmResources,
    after_their_needs,
    selected,
)
from lerobot_focal.bench.run.stages import measurement_stages, offline_stages  # noqa: E402
from lerobot_focal.bench.workdir import MEASUREMENTS_FILE, OFFLINE_FILE, OFFLINE_SHIFT_FILE, STATUS_FILE  # noqa: E402
from lerobot_focal.constants import TASK_IDS, task_name  # noqa: E402
from lerobot_focal.cpu_features import cpu_description  # noqa: E402
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES  # noqa: E402
from lerobot_focal.errors import UserError, missing_sim_extra  # noqa: E402

logger = logging.getLogger("lerobot_focal.bench")


def _subset(
    parser: argparse.ArgumentParser, flag: str, values: list[str] | None, valid: tuple[str, ...]
) -> tuple[str, ...] | None:
    """The selected values, or `<prog>: error: ...` (exit 2) naming the unknown ones and the choices."""
    if values is None:
        return None
    unknown = [v for v in values if v not in valid]
    if unknown:
        parser.error(f"{flag} must be among {list(valid)}. Got unknown {unknown}.")
    return tuple(values)


def _tasks(parser: argparse.ArgumentParser, values: list[str] | None) -> tuple[str, ...] | None:
    """`--tasks` as short names; each may be given as a short name or a gym id."""
    if values is None:
        return None
    try:
        return tuple(task_name(v) for v in values)
    except ValueError as error:
        parser.error(f"--tasks: {error}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lerobot-focal-bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--preset",
        required=True,
        help=f"one of {list(PRESETS)}, or a preset file (.yaml) such as studies/presets/cpu_screen.yaml",
    )
    parser.add_argument(
        "--tasks", nargs="+", default=None, help=f"subset of {list(TASK_IDS)} (or their gym ids)"
    )
    parser.add_argument(
        "--scenes", nargs="+", default=None, help=f"evaluation scenes, subset of {list(SCENES)}"
    )
    parser.add_argument(
        "--seeds", nargs="+", type=int, default=None, help="training seeds, a subset of the preset's"
    )
    parser.add_argument("--contenders", nargs="+", default=None, help=f"subset of {list(known_contenders())}")
    parser.add_argument(
        "--output",
        type=Path,
        default=None,
        help="results folder (default docs/benchmarks/<preset>; for smoke <work dir>/report)",
    )
    parser.add_argument(
        "--work-dir", type=Path, default=None, help="work folder (default outputs/bench/<preset>)"
    )
    parser.add_argument(
        "--skip-measurements",
        action="store_true",
        help="no cost/attention measurements (the held-out action error, `offline/*`, still runs: it is "
        "the cheap learning signal)",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="GLOB",
        help="run only the stages whose name matches one of these, e.g. 'measure/*' or 'train/act/*' "
        "'eval/act/*' (others stay pending)",
    )
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: write results.md/json from the stages finished so far (e.g. while a run goes on)",
    )
    parser.add_argument(
        "--plan",
        action="store_true",
        help="run nothing: print the runs, checkpoints, episodes, comparisons and the core-hours they cost "
        "(from the stage times measured in --work-dir and in --timings)",
    )
    parser.add_argument(
        "--timings",
        type=Path,
        action="append",
        default=[],
        metavar="STATUS_JSON",
        help="with --plan: another work dir's status.json whose finished stages give measured times "
        "(repeatable; the work dir's own status.json is always read)",
    )
    parser.add_argument(
        "--processes",
        type=int,
        default=2,
        help="with --plan: bench processes run side by side, one core each, for the wall-time estimate",
    )
    parser.add_argument(
        "--include-report",
        type=Path,
        action="append",
        default=[],
        metavar="REPORT",
        help="a report (folder or results.json) of an earlier run of this preset in another work dir: the "
        "runs it finished are not trained or evaluated again, and its results (every episode, curves, "
        "costs, provenance) fill in what this work dir lacks (repeatable; this work dir's own runs win)",
    )
    parser.add_argument(
        "--allow-mixed-provenance",
        action="store_true",
        help="write the report even if its runs trained on different demos or preset settings (marked)",
    )
    parser.add_argument(
        "--fp32",
        action="store_true",
        help="train in fp32 where the preset trains with bf16 autocast (cpu presets): for a CPU without "
        "native bf16 (avx512_bf16 or amx_bf16), where autocast emulates it and a training step is many "
        "times slower; each run's provenance then carries another preset hash, which the report marks",
    )
    parser.add_argument(
        "--overwrite-report",
        action="store_true",
        help="replace a report in --output even if it holds finished stages this work dir lacks (refused "
        "otherwise, so a committed report is never silently replaced by an emptier one)",
    )
    where = parser.add_argument_group("where stages run")
    where.add_argument(
        "--executor",
        choices=("local", "slurm"),
        default="local",
        help="local: this machine (--workers stages at once); slurm: one SLURM job per stage, through "
        "submitit, the work dir on a filesystem the nodes share (docs/benchmarks/README.md#on-a-cluster)",
    )
    where.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local: stages run at once, each in a process pinned to its share of the cores with as many "
        "torch threads (default 1: one stage at a time, in this process)",
    )
    where.add_argument("--max-jobs", type=int, default=8, help="slurm: jobs queued or running at once")
    where.add_argument("--slurm-partition", default=None, help="slurm: partition (default: the cluster's)")
    where.add_argument(
        "--slurm-gpus-per-job",
        type=int,
        default=None,
        help="slurm: GPUs of a training, evaluation or measurement job (default 1 for a preset on cuda, "
        "else 0); recording and view jobs get none",
    )
    where.add_argument("--slurm-cpus-per-job", type=int, default=4, help="slurm: CPUs of each job")
    where.add_argument(
        "--slurm-time", type=int, default=240, metavar="MINUTES", help="slurm: time limit of each job"
    )
    where.add_argument(
        "--slurm-setup",
        action="append",
        default=[],
        metavar="LINE",
        help="slurm: a shell line each job runs first, e.g. 'module load cuda' or 'source .venv/bin/activate' "
        "(repeatable)",
    )
    return parser


def executor_for(parser: argparse.ArgumentParser, args: argparse.Namespace, preset, work: Path):
    """The executor the flags ask for (see `lerobot_focal.bench.run.scheduler`)."""
    if args.executor == "slurm":
        if args.workers != 1:
            parser.error("--workers is for --executor local; SLURM runs up to --max-jobs jobs at once.")
        if args.max_jobs < 1 or args.slurm_cpus_per_job < 1 or args.slurm_time < 1:
            parser.error("--max-jobs, --slurm-cpus-per-job and --slurm-time must be at least 1.")
        gpus = args.slurm_gpus_per_job
        if gpus is None:
            gpus = 1 if preset.device.startswith("cuda") else 0
        resources = SlurmResources(
            partition=args.slurm_partition,
            gpus_per_job=gpus,
            cpus_per_job=args.slurm_cpus_per_job,
            time_min=args.slurm_time,
            setup=tuple(args.slurm_setup),
        )
        return SlurmExecutor(work / "slurm", resources, max_jobs=args.max_jobs)
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}.")
    if args.workers == 1:
        return InProcess()
    try:
        return LocalProcesses(args.workers)
    except ValueError as error:
        parser.error(str(error))


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    parser = build_parser()
    args = parser.parse_args(argv)
    if (missing := missing_sim_extra(parser.prog)) is not None:
        parser.error(missing)
    try:
        return _run(parser, args, argv)
    except UserError as error:  # e.g. an eval folder whose labels contradict its eval_env.json
        parser.exit(2, f"{parser.prog}: error: {error}\n")


def _run(parser: argparse.ArgumentParser, args: argparse.Namespace, argv: list[str] | None) -> int:
    pyplot()  # the plots need the bench extra: say so now, not after hours of stages
    try:
        preset = get_preset(args.preset)
    except ValueError as error:
        parser.error(str(error))
    if preset.contenders_file is not None:  # for this process, and the stages' and jobs' processes
        os.environ[PILOTS_ENV] = preset.contenders_file
    if args.fp32:
        preset = replace(preset, use_amp=False)
    tasks = _tasks(parser, args.tasks)
    scenes = _subset(parser, "--scenes", args.scenes, SCENES)
    if args.seeds is not None and (unknown := sorted(set(args.seeds) - set(preset.seeds))):
        parser.error(
            f"--seeds {unknown} are not seeds of preset {preset.name!r}; choose from {list(preset.seeds)}."
        )
    contenders = _subset(parser, "--contenders", args.contenders, tuple(known_contenders()))
    runs = preset.runs(
        tasks=tasks, contenders=contenders, scenes=scenes, seeds=tuple(args.seeds) if args.seeds else None
    )
    if not runs:
        parser.error("nothing to run: the --tasks/--contenders/--scenes selection leaves no evaluation.")
    work = args.work_dir or Path("outputs/bench") / preset.name
    included = load_included_reports(args.include_report, preset)
    # The runs an included report finished are not run again: their results come from it.
    every_run = Benchmark(preset, runs, work)
    continued = continued_runs(every_run, included)
    runs = [run for run in runs if run.label not in continued]
    if continued:
        logger.info(
            "%d run(s) taken whole from the included report(s): %s", len(continued), sorted(continued)
        )
    measurements_file = work / MEASUREMENTS_FILE
    offline_file, shift_file = work / OFFLINE_FILE, work / OFFLINE_SHIFT_FILE

    def every_stage(bench: Benchmark) -> list:
        scoring = offline_stages(bench, offline_file, shift_file)
        if not args.skip_measurements:
            scoring += measurement_stages(bench, measurements_file)
        return after_their_needs(bench.plan(), scoring)

    bench = Benchmark(preset, runs, work)
    stages = every_stage(bench)
    executor = executor_for(parser, args, preset, work)
    if args.plan:
        # Rates also from the stages of continued runs, as the included reports timed them.
        statuses = read_statuses([work / STATUS_FILE, *args.timings]) + [r["status"] for r in included]
        planned = every_stage(every_run) if continued else stages
        rates = plan_rates(planned, statuses, cpu_description(), speed_factors(preset, planned))
        # On SLURM the wall time is that of --max-jobs jobs side by side.
        processes = executor.slots if args.executor == "slurm" else args.processes
        sys.stdout.write(describe_plan(preset, runs, stages, rates, processes=processes))
        if args.executor == "slurm":
            sys.stdout.write(describe_jobs(stages, executor))
        return 0
    out = args.output or (Path("docs/benchmarks") / preset.name if preset.publish else work / "report")
    # Now, not after hours of stages.
    check_report_target(out, merged_status(bench.status, included), overwrite=args.overwrite_report)
    if not args.report_only:
        refuse_emulated_bf16(preset, selected(stages, args.only))
    start = time.time()
    logger.info("preset %s: %d runs, %d stages; work dir %s", preset.name, len(runs), len(stages), work)
    if not args.report_only:
        bench.execute(stages, only=args.only, executor=executor)
    status = merged_status(bench.status, included)
    pending = [s.name for s in stages if not s.done() and status.get(s.name, {}).get("status") != "done"]
    command = "lerobot-focal-bench " + shlex.join(argv if argv is not None else sys.argv[1:])
    path = write_report(
        preset,
        work,
        out,
        command=command,
        included=included,
        pending=pending,
        allow_mixed_provenance=args.allow_mixed_provenance,
    )
    failed = [n for n, s in bench.status.items() if s.get("status") in ("failed", "skipped")]
    logger.info("results in %s (this invocation: %.1f min)", path, (time.time() - start) / 60)
    if failed:
        logger.error("%d stage(s) failed or were skipped: %s (see %s)", len(failed), failed, path)
        return 1
    if pending and not args.report_only and args.only is None:
        logger.error("%d stage(s) still pending: %s", len(pending), pending)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
