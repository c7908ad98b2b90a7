"""The GPU window's plan: each phase's estimated device time, the calls that run them within the device's
limits, and the total against its 15 minutes (start-up included).

    python dev/gpu_window/gpu_window_plan.py --preset studies/presets/gpu_window.yaml [--contenders C...] [--scenes S...]
        [--wheels .whl] [--phase-limit 480] [--skip-measurements] [--phase PHASE]

Without --phase it prints the plan (what `bash dev/gpu_window/gpu_window.sh --dry-run` shows); with --phase
one line, `<seconds> <what the estimate counts>`, which the window prints before it starts that phase. The
rates come from gpu_window_rates.toml beside this file (--rates): no GPU has run this project, so the rates
on the GPU are assumptions, each with its basis written there. The estimates are for whole phases: a phase
resumed in a later call has less left.
"""

import argparse
import json
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
RATES = HERE / "gpu_window_rates.toml"
PHASES = ("install", "data", "train", "eval", "report")
# The device time a session has, all calls and the machine's start-up together (the device README).
DEVICE_BUDGET_S = 15 * 60
# One command of the device tool runs at most 10 minutes; a phase stops itself before that.
DEFAULT_PHASE_LIMIT_S = 480


@dataclass(frozen=True)
class Estimate:
    """A phase's estimated device time and what it counts."""

    phase: str
    seconds: float
    basis: str


def load_rates(path: Path = RATES) -> dict:
    return tomllib.loads(Path(path).read_text())


def count_carries(wheels: Path | None, rates: dict) -> tuple[int, str]:
    """(carries, where the number comes from): the wheel set's manifest (beside its carries or in one of
    them), else the rates file's."""
    manifests = (
        []
        if wheels is None
        else [Path(wheels) / "manifest.json", *Path(wheels).glob("carry-*/manifest.json")]
    )
    for manifest in manifests:
        if manifest.exists():
            return len(json.loads(manifest.read_text())["carries"]), f"the set in {wheels}"
    return rates["install"]["carries"], "assumed: no wheel set at hand"


def steps_per_second(rates: dict, contender: str) -> float:
    known = rates["train"]["steps_per_s"]
    if contender not in known:
        raise ValueError(
            f"[train.steps_per_s] of {RATES.name} has no rate for contender {contender!r}; it has {sorted(known)}."
        )
    return known[contender]


def install_parts(rates: dict, carries: int) -> list[float]:
    """Seconds of the install in each of its calls: one carry each, the last one with the smoke check."""
    install = rates["install"]
    parts = [float(install["carry_s"])] * max(carries, 1)
    parts[-1] += install["smoke_s"]
    return parts


def install_estimate(rates: dict, carries: int) -> Estimate:
    install = rates["install"]
    return Estimate(
        "install",
        sum(install_parts(rates, carries)),
        f"{carries} carries x {install['carry_s']} s, one per call, and the smoke check ({install['smoke_s']} s)",
    )


def estimates(
    preset, runs: list, rates: dict, carries: int, *, skip_measurements: bool = False
) -> list[Estimate]:
    """Each phase's estimated device time for `runs` of `preset` (a `BenchPreset` and its `Run`s)."""
    from lerobot_focal.bench.contenders import get_contender

    data, train, ev, report = (rates[k] for k in ("data", "train", "eval", "report"))
    phases = [install_estimate(rates, carries)]

    # Data: one recording of the training demos and one of the held-out demos per (task, training scene),
    # then the dataset views; the recorders of one recording run in parallel.
    def recording(demos: int) -> float:
        rounds = math.ceil(demos / preset.record_workers)
        return data["record_start_s"] + rounds * data["record_s_per_demo"]

    recordings = {(r.task, r.train_scene) for r in runs}
    shifted = {(r.task, s) for r in runs for s in r.eval_scenes if s != r.train_scene}
    shifted = shifted if preset.shifted_heldout_every else set()
    views = {get_contender(r.contender).view for r in runs} - {"rgbd"}
    seconds = len(recordings) * (recording(preset.num_demos) + recording(preset.heldout_demos))
    seconds += len(shifted) * recording(preset.heldout_demos)
    seconds += len(views) * (len(recordings) * 2 + len(shifted)) * data["view_s"]
    phases.append(
        Estimate(
            "data",
            seconds,
            f"{len(recordings)} recording(s) of {preset.num_demos} + {preset.heldout_demos} held-out demos on "
            f"{preset.record_workers} recorders, {len(shifted)} shifted held-out, {len(views)} view kind(s)",
        )
    )

    # Training and evaluation: one process per contender, side by side; each phase lasts its slowest.
    by_contender: dict[str, list] = {}
    for run in runs:
        by_contender.setdefault(run.contender, []).append(run)
    save_every = max(1, preset.steps // preset.curve_points)
    train_s, eval_s = {}, {}
    for contender, its in by_contender.items():
        rate = steps_per_second(rates, contender)
        steps = sum(preset.train_steps(r) for r in its)
        checkpoints = sum(preset.train_steps(r) // save_every for r in its)
        train_s[contender] = len(its) * train["start_s"] + steps / rate + checkpoints * train["checkpoint_s"]
        rounds = math.ceil(preset.eval_episodes / preset.eval_batch_size)
        cells = sum(len(preset.eval_steps_in(r, s)) for r in its for s in r.eval_scenes)
        scored = checkpoints
        if preset.shifted_heldout_every:
            scored += sum(
                (preset.train_steps(r) // preset.shifted_heldout_every) * (len(r.eval_scenes) - 1)
                for r in its
            )
        eval_s[contender] = (
            cells * (ev["start_s"] + rounds * ev["round_s"]) + scored * ev["offline_s_per_checkpoint"]
        )
    slowest = max(train_s, key=train_s.get)
    phases.append(
        Estimate(
            "train",
            train_s[slowest],
            "side by side, the slowest: "
            + ", ".join(f"{c} {s:.0f} s at {steps_per_second(rates, c)} steps/s" for c, s in train_s.items()),
        )
    )
    slowest = max(eval_s, key=eval_s.get)
    phases.append(
        Estimate(
            "eval",
            eval_s[slowest],
            f"side by side, the slowest: {preset.eval_episodes} episodes per cell in rounds of "
            f"{preset.eval_batch_size} envs, and the held-out scoring; "
            + ", ".join(f"{c} {s:.0f} s" for c, s in eval_s.items()),
        )
    )
    measured = 0 if skip_measurements else report["measurements_s"]
    phases.append(
        Estimate(
            "report",
            measured + report["report_s"],
            "the report only" if skip_measurements else "cost and attention measurements, then the report",
        )
    )
    return phases


def calls(phases: list[Estimate], install: list[float], limit: float) -> list[list[tuple[str, float]]]:
    """The calls of `gpu_window.sh --phase all` that run `phases` (the install in the `install` parts of
    `install_parts`): each carry comes in a call of its own, a phase starts only where its estimate fits
    what is left of the call's `limit` (the first of a call always starts), and one longer than a call
    resumes in the next. Each call: [(phase, seconds)]."""
    units = [("install", seconds, True) for seconds in install]
    units += [(e.phase, e.seconds, False) for e in phases if e.phase != "install"]
    plan: list[list[tuple[str, float]]] = [[]]
    used = 0.0
    for phase, seconds, own_call in units:
        if plan[-1] and (own_call or used + seconds > limit):
            plan.append([])
            used = 0.0
        while used + seconds > limit:
            part = limit - used
            plan[-1].append((phase, part))
            plan.append([])
            used, seconds = 0.0, seconds - part
        plan[-1].append((phase, seconds))
        used += seconds
    return plan


def total_seconds(plan: list[list[tuple[str, float]]], rates: dict) -> float:
    """Device time in all: the machine's start, each call's overhead and the work of every call."""
    machine = rates["machine"]
    work = sum(seconds for call in plan for _, seconds in call)
    return machine["startup_s"] + len(plan) * machine["call_overhead_s"] + work


def describe(
    preset_name: str, phases: list[Estimate], plan, rates: dict, carries_from: str, limit: float
) -> str:
    machine = rates["machine"]
    total = total_seconds(plan, rates)
    lines = [
        f"gpu_window plan: preset {preset_name}, phases of at most {limit:.0f} s per call",
        f"  the rates are in {RATES.relative_to(HERE.parents[1])}: no GPU has run this project, so every GPU "
        "rate there is an assumption (each with its basis); replace them with a window's measured times",
        f"  carries: {carries_from}",
        "",
        f"  {'phase':<8} {'estimate':>9}  what it counts",
    ]
    lines += [f"  {e.phase:<8} {e.seconds:>7.0f} s  {e.basis}" for e in phases]
    lines += ["", f"  {len(plan)} calls of `bash dev/gpu_window/gpu_window.sh --phase all`:"]
    for index, call in enumerate(plan, 1):
        parts = ", ".join(f"{phase} {seconds:.0f} s" for phase, seconds in call)
        lines.append(f"    call {index}: {parts} ({sum(s for _, s in call):.0f} s)")
    fits = "within" if total <= DEVICE_BUDGET_S else "OVER"
    lines += [
        "",
        f"  total: {total:.0f} s = {machine['startup_s']} s start-up (assumed) + {len(plan)} calls x "
        f"{machine['call_overhead_s']} s overhead (assumed) + the phases; {fits} the {DEVICE_BUDGET_S} s "
        "(15 min) of device time",
    ]
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default=str(HERE.parents[1] / "studies" / "presets" / "gpu_window.yaml"))
    parser.add_argument("--contenders", nargs="+", default=None)
    parser.add_argument("--scenes", nargs="+", default=None)
    parser.add_argument("--seeds", nargs="+", type=int, default=None)
    parser.add_argument("--wheels", type=Path, default=None, help="a wheel set, for its number of carries")
    parser.add_argument("--rates", type=Path, default=RATES)
    parser.add_argument("--phase-limit", type=float, default=DEFAULT_PHASE_LIMIT_S)
    parser.add_argument("--skip-measurements", action="store_true")
    parser.add_argument("--phase", choices=PHASES, default=None, help="print this phase's estimate alone")
    parser.add_argument(
        "--preflight",
        action="store_true",
        help="for gpu_window.sh: refuse a cuda preset without a GPU, then print `contenders C...` and "
        "`estimate PHASE SECONDS BASIS` lines",
    )
    return parser


def require_device(preset) -> str | None:
    """The GPU's name when `preset` trains on cuda (None for a CPU preset).

    Raises:
        ValueError: it trains on cuda and torch sees no GPU.
    """
    if preset.device != "cuda":
        return None
    import torch

    if not torch.cuda.is_available():
        raise ValueError(
            f"preset {preset.name!r} trains on cuda, but torch sees no GPU here. For a dry run on the CPU: "
            "--preset smoke --contenders act focal_cvae --scenes normal"
        )
    return torch.cuda.get_device_name()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    rates = load_rates(args.rates)
    carries, carries_from = count_carries(args.wheels, rates)
    if args.phase == "install":  # before the install, the project may not import yet
        estimate = install_estimate(rates, carries)
        sys.stdout.write(f"{estimate.seconds:.0f} {estimate.basis}\n")
        return 0
    from lerobot_focal.bench.presets import get_preset

    try:
        preset = get_preset(args.preset)
        runs = preset.runs(
            contenders=tuple(args.contenders) if args.contenders else None,
            scenes=tuple(args.scenes) if args.scenes else None,
            seeds=tuple(args.seeds) if args.seeds else None,
        )
        phases = estimates(preset, runs, rates, carries, skip_measurements=args.skip_measurements)
        gpu = require_device(preset) if args.preflight else None
    except ValueError as error:
        parser.error(str(error))
    if args.preflight:
        if gpu is not None:
            sys.stderr.write(f"gpu_window: GPU {gpu}\n")
        lines = [f"contenders {' '.join(args.contenders or preset.contenders)}"]
        lines += [f"estimate {e.phase} {e.seconds:.0f} {e.basis}" for e in phases]
        sys.stdout.write("\n".join(lines) + "\n")
        return 0
    if args.phase is not None:
        (estimate,) = [e for e in phases if e.phase == args.phase]
        sys.stdout.write(f"{estimate.seconds:.0f} {estimate.basis}\n")
        return 0
    plan = calls(phases, install_parts(rates, carries), args.phase_limit)
    sys.stdout.write(describe(preset.name, phases, plan, rates, carries_from, args.phase_limit))
    return 0


if __name__ == "__main__":
    sys.exit(main())
