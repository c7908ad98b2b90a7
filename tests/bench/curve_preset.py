"""A cpu-size preset with a rollout curve beyond its budget and a second-seed contender pair, as the
curve's tests need (the cpu preset's own curve ends at its budget)."""

from dataclasses import replace

from lerobot_focal.bench.presets import CPU_ONE_SEED, SMOKE

CPU = replace(
    CPU_ONE_SEED,
    name="cpu_curve_test",
    contenders=("focal_cvae", "act", "act_depth"),
    extra_train_scenes={"focal_cvae": ("background_color",), "act": ("background_color",)},
    steps=8000,
    curve_points=16,
    rollout_curve_contender="act",
    rollout_curve_steps=(2000, 4000, 6000, 8000, 10_000, 12_000),
    rollout_curve_compared=("focal_cvae",),
)

# The smoke preset's sizes with LeRobot's ACT, ACT + depth and focal_cvae, one seed: the stage mechanics'
# tests name these runs.
SMALL = replace(
    SMOKE,
    contenders=("act", "act_depth", "focal_cvae"),
    seeds=(1000,),
    eval_checkpoints=1,
    extra_train_scenes={},
    comparisons=(),
    rollout_curve_contender="act",
)
