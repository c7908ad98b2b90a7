"""A cpu-size preset with a rollout curve beyond its budget, as the curve's tests need (the cpu preset's
own curve ends at its budget)."""

from dataclasses import replace
from pathlib import Path

from lerobot_focal.bench.presets import SMOKE, BenchPreset, get_preset

STUDIES = Path(__file__).resolve().parents[2] / "studies" / "presets"


def study_preset(name: str) -> BenchPreset:
    """The study preset studies/presets/<name>.yaml."""
    return get_preset(str(STUDIES / f"{name}.yaml"))


CPU_ONE_SEED = study_preset("cpu_one_seed")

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
