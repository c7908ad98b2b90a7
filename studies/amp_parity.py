"""bf16 parity study: does mixed precision change what a contender learns?

Trains each contender to 2000 steps on the cpu preset's demos, sizes and seed, once in fp32 and once with
`lerobot-train --policy.use_amp=true` (bf16 autocast on the CPU), scores every checkpoint's held-out action
L1 with the bench's offline stage, and prints the curves side by side with the bf16 / fp32 ratio and the
training step times read from LeRobot's logs. The cpu preset adopts bf16 only if every contender's bf16
error is within 5% of its fp32 error.

Both precisions share one recording: the bf16 work dir links the fp32 work dir's `datasets`.

    # record once (both cores), then one process per core and precision:
    python studies/amp_parity.py --work-dir /work/amp --only 'record*' 'view*'
    taskset -c 0 python studies/amp_parity.py --work-dir /work/amp --dtype fp32
    taskset -c 1 python studies/amp_parity.py --work-dir /work/amp --dtype bf16
    python studies/amp_parity.py --work-dir /work/amp --report docs/benchmarks/amp_parity.json
"""

import argparse
import json
import re
import statistics
import sys
from dataclasses import replace
from pathlib import Path

from lerobot_focal.video_backend import quiet_dataset_writing

quiet_dataset_writing()

from lerobot_focal.bench.presets import load_preset_file  # noqa: E402
from lerobot_focal.bench.run.runner import Benchmark  # noqa: E402
from lerobot_focal.bench.run.stages import offline_stages  # noqa: E402

CPU = load_preset_file(Path(__file__).resolve().parent / "presets" / "cpu_one_seed.yaml")

CONTENDERS = ("act", "focal_cvae")
DTYPES = ("fp32", "bf16")
TOLERANCE = 0.05
PARITY = replace(
    CPU,
    name="cpu_amp_parity",
    description="fp32 against bf16 training at the cpu preset's data and sizes, 2000 steps",
    contenders=CONTENDERS,
    eval_scenes=("normal",),
    extra_train_scenes={},
    steps=2000,
    curve_points=4,
    rollout_curve_steps=(),
    shifted_heldout_every=None,
    publish=False,
)


def bench_for(work: Path, dtype: str) -> Benchmark:
    preset = replace(PARITY, use_amp=dtype == "bf16")
    root = work / dtype
    root.mkdir(parents=True, exist_ok=True)
    shared = work / "fp32" / "datasets"
    if dtype != "fp32" and not (root / "datasets").exists():
        shared.mkdir(parents=True, exist_ok=True)
        (root / "datasets").symlink_to(shared.resolve(), target_is_directory=True)
    return Benchmark(preset, preset.runs(), root)


def run(work: Path, dtype: str, only: list[str] | None) -> None:
    bench = bench_for(work, dtype)
    stages = [s for s in bench.plan() if s.kind != "eval"]
    stages += offline_stages(bench, bench.work / "offline.json", bench.work / "offline_shift.json")
    bench.execute(stages, only=only)


def step_times(log_dir: Path, label: str) -> list[float]:
    """`updt_s` of every log line of `label`'s lerobot-train log (LeRobot's per-step update time)."""
    times = []
    for log in log_dir.glob(f"train_{label}_*.log"):
        times += [float(t) for t in re.findall(r"updt_s:([0-9.]+)", log.read_text())]
    return times


def report(work: Path, out: Path) -> None:
    rows = {}
    for dtype in DTYPES:
        offline = json.loads((work / dtype / "offline.json").read_text())["transfer_cube"]
        for contender in CONTENDERS:
            curve = offline[contender]
            times = step_times(work / dtype / "logs", contender)
            rows.setdefault(contender, {})[dtype] = {
                "steps": curve["steps"],
                "action_l1": curve["action_l1"],
                "median_update_s": statistics.median(times[1:]) if len(times) > 1 else None,
            }
    verdict = {}
    print(f"{'contender':<12} {'step':>6} {'fp32 L1':>9} {'bf16 L1':>9} {'ratio':>7}")
    for contender, by_dtype in rows.items():
        fp32, bf16 = by_dtype["fp32"], by_dtype["bf16"]
        ratios = []
        for step, a, b in zip(fp32["steps"], fp32["action_l1"], bf16["action_l1"], strict=True):
            ratios.append(b / a)
            print(f"{contender:<12} {step:>6} {a:>9.4f} {b:>9.4f} {b / a:>6.3f}x")
        final = ratios[-1]
        time_ratio = (
            bf16["median_update_s"] / fp32["median_update_s"]
            if fp32["median_update_s"] and bf16["median_update_s"]
            else None
        )
        verdict[contender] = {
            "final_ratio": final,
            "within_tolerance": abs(final - 1) <= TOLERANCE,
            "update_s_ratio": time_ratio,
        }
        print(
            f"{contender:<12} at {fp32['steps'][-1]}: bf16/fp32 L1 {final:.3f}x "
            f"({'within' if abs(final - 1) <= TOLERANCE else 'outside'} {TOLERANCE:.0%}); update time "
            + (f"{time_ratio:.2f}x" if time_ratio else "n/a")
        )
    adopt = all(v["within_tolerance"] for v in verdict.values())
    print(f"adopt bf16 for every contender: {adopt}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "preset": PARITY.name,
                "steps": PARITY.steps,
                "tolerance": TOLERANCE,
                "curves": rows,
                "verdict": verdict,
                "adopt_bf16": adopt,
            },
            indent=2,
        )
        + "\n"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--work-dir", type=Path, required=True)
    parser.add_argument("--dtype", choices=DTYPES, default="fp32")
    parser.add_argument("--only", nargs="+", default=None, help="stage name patterns (bench --only)")
    parser.add_argument("--report", type=Path, default=None, help="write the comparison JSON here")
    args = parser.parse_args(argv)
    if args.report is not None:
        report(args.work_dir, args.report)
    else:
        run(args.work_dir, args.dtype, args.only)
    return 0


if __name__ == "__main__":
    sys.exit(main())
