"""The budget pilot of campaign 1: the rule that declares the cpu campaign's training budget.

LeRobot's ACT with the trainable trunk norm (`act_trainable_norm`, the campaign's "ACT"), one seed (1000),
on the cpu preset's normal demos and settings (bf16, its widths, batch and learning rate), rolled out in
20 normal-scene episodes (seeds 100000-100019) at 4000, 6000, 8000 and 10000 steps. The budget is the
smallest of these steps at which it transfers in at least half of them, or 10000 if none does; the script
stops training and rolling out once a step has decided it. focal_cvae's first seed is rolled out at the
same steps by the campaign itself (the rule needs only ACT).

    taskset -c 0 python studies/budget_pilot.py --work-dir /work/budget        # resumable
    python studies/budget_pilot.py --work-dir /work/budget --report docs/benchmarks/budget_pilot.json

`--work-dir` may share an earlier cpu-size work dir's `datasets` (linked with --datasets): the same 50
demos, as the provenance fingerprint checks.
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from lerobot_focal.video_backend import quiet_dataset_writing

quiet_dataset_writing()

from lerobot_focal.bench.presets import load_preset_file  # noqa: E402

CPU = load_preset_file(Path(__file__).resolve().parent / "presets" / "cpu_one_seed.yaml")
from lerobot_focal.bench.provenance import read_provenance  # noqa: E402
from lerobot_focal.bench.report.analyse.curves import choose_budget, curve_rates  # noqa: E402
from lerobot_focal.bench.report.collect.collected import read_rollout_curves  # noqa: E402
from lerobot_focal.bench.run.runner import Benchmark  # noqa: E402
from lerobot_focal.constants import TASK_IDS  # noqa: E402

CURVE_STEPS = (4000, 6000, 8000, 10_000)
TARGET = 0.5
PILOT = replace(
    CPU,
    name="cpu_budget_pilot",
    description="the campaign's budget rule: act_trainable_norm's normal-scene rollouts at 4k-10k steps",
    contenders=("act_trainable_norm",),
    eval_scenes=("normal",),
    extra_train_scenes={},
    steps=max(CURVE_STEPS),
    curve_points=20,  # checkpoints every 500 steps, as the cpu preset
    rollout_curve_contender="act_trainable_norm",
    rollout_curve_steps=CURVE_STEPS,
    rollout_curve_compared=(),
    rollout_curve_episodes=20,
    rollout_curve_target=TARGET,
    shifted_heldout_every=None,
    publish=False,
)


def decided(bench: Benchmark) -> dict | None:
    """The budget once the finished curve points decide it (a step reaching the target, or all of them)."""
    curves = curve_rates(read_rollout_curves(bench.work, PILOT))
    points = curves.get("act_trainable_norm", {}).get(TASK_IDS["transfer_cube"])
    if not points:
        return None
    choice = choose_budget(points, TASK_IDS["transfer_cube"], TARGET)
    if choice["reached"]:
        return {"budget": choice["step"], "rate": choice["rate"], "points": points}
    if len(points) == len(CURVE_STEPS):
        return {"budget": max(CURVE_STEPS), "rate": None, "points": points}
    return None


def run(work: Path, datasets: Path | None) -> None:
    work.mkdir(parents=True, exist_ok=True)
    if datasets is not None and not (work / "datasets").exists():
        (work / "datasets").symlink_to(datasets.resolve(), target_is_directory=True)
    bench = Benchmark(PILOT, PILOT.runs(), work)
    stages = [s for s in bench.plan() if not s.name.startswith("eval/")]
    # Train in 2000-step legs and roll out each curve point as soon as it exists, so that training stops
    # once a point has decided the budget.
    for step in CURVE_STEPS:
        if decided(bench):
            break
        # Training to `step` (checkpoints every 500 steps, as the pilot's), resumed from the last leg.
        leg = replace(PILOT, steps=step, curve_points=step // 500, rollout_curve_steps=())
        leg_bench = Benchmark(leg, leg.runs(), work)
        leg_bench.execute([s for s in leg_bench.plan() if s.name.startswith(("record", "view", "train"))])
        bench.execute(stages, only=f"curve/*/{step}")
    print(json.dumps(decided(bench), indent=2))


def report(work: Path, out: Path) -> None:
    bench = Benchmark(PILOT, PILOT.runs(), work)
    result = decided(bench)
    if result is None:
        raise SystemExit(f"The curve points in {work} do not decide the budget yet: run the pilot on.")
    train_dir = bench.train_dir(PILOT.runs()[0])
    payload = {"rule": __doc__.split("\n\n")[1], **result, "provenance": read_provenance(train_dir)}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(payload, indent=2) + "\n")
    print(json.dumps({k: payload[k] for k in ("budget", "rate")}, indent=2))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--work-dir", type=Path, required=True)
    parser.add_argument(
        "--datasets", type=Path, default=None, help="an existing cpu-size work dir's datasets/"
    )
    parser.add_argument("--report", type=Path, default=None, help="write the decided budget here")
    args = parser.parse_args(argv)
    if args.report is not None:
        report(args.work_dir, args.report)
    else:
        run(args.work_dir, args.datasets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
