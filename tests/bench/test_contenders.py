"""Contender flags parse into the configs lerobot-train builds, with equal budgets for every contender."""

import draccus
import lerobot.policies  # noqa: F401  (registers LeRobot's policy configs, as lerobot-train does)
import pytest
from lerobot.configs.train import TrainPipelineConfig

from lerobot_focal.bench.contenders import CONTENDERS
from lerobot_focal.bench.presets import CPU, GPU, SMOKE, get_preset


def _parse(flags: list[str]) -> TrainPipelineConfig:
    return draccus.parse(TrainPipelineConfig, args=["--dataset.repo_id=local/x", *flags])


@pytest.mark.parametrize("name", list(CONTENDERS))
def test_flags_build_the_intended_policy(name):
    contender = CONTENDERS[name]
    policy = _parse(contender.train_flags(CPU)).policy
    assert policy.type == contender.policy_type
    assert policy.dim_model == CPU.size.dim_model and policy.chunk_size == CPU.size.chunk_size
    assert policy.optimizer_lr == CPU.lr and policy.pretrained_backbone_weights is None
    if contender.policy_type == "focal_cvae":
        assert (policy.use_depth, policy.use_mfa, policy.use_saliency) == (
            contender.use_depth,
            contender.use_mfa,
            contender.use_saliency,
        )
        # Without MFA the encoder is exactly as deep as ACT's.
        assert policy.n_encoder_layers_without_mfa == CPU.size.n_encoder_layers
        assert policy.rpe_table_size is None  # derived from the frames by validate_features()
    else:
        assert policy.n_encoder_layers == CPU.size.n_encoder_layers


def test_photometric_augmentation_is_lerobots_default_less_the_warp():
    from lerobot.transforms.transforms import ImageTransformsConfig

    jitter = _parse(CONTENDERS["focal_cvae_color_jitter"].train_flags(CPU)).dataset.image_transforms
    photometric = _parse(CONTENDERS["act_photometric"].train_flags(CPU)).dataset.image_transforms
    assert jitter.enable and photometric.enable
    assert jitter.tfs == ImageTransformsConfig().tfs and "affine" in jitter.tfs
    assert sorted(photometric.tfs) == ["brightness", "contrast", "hue", "saturation", "sharpness"]
    for name, tf in photometric.tfs.items():
        default = jitter.tfs[name]
        assert (tf.weight, tf.type) == (default.weight, default.type)
        assert {k: tuple(v) for k, v in tf.kwargs.items()} == {k: tuple(v) for k, v in default.kwargs.items()}


def test_runs_of_the_cpu_preset_are_campaign_one():
    runs = CPU.runs()
    rivals = ("focal_cvae", "act_trainable_norm", "act_depth_trainable_norm")
    # 3 seeds x 2 training scenes for each rival with equal trunks, one seed x 2 for stock ACT: 20 runs.
    assert len(runs) == 20
    trained = {(r.contender, r.train_scene, r.seed) for r in runs}
    assert trained == {
        (c, scene, seed)
        for c in rivals
        for scene in ("normal", "background_color")
        for seed in (1000, 2000, 3000)
    } | {("act", "normal", 1000), ("act", "background_color", 1000)}
    deficient = {"normal", "dim", "shadow", "overexposed", "background_color"}
    assert all(set(r.eval_scenes) == deficient for r in runs if r.train_scene == "normal")
    assert all(r.eval_scenes == ("background_color",) for r in runs if r.train_scene != "normal")
    # Primary cells pool the last 3 checkpoints x 10 episodes; secondary cells the budget's alone.
    normal = next(r for r in runs if r.train_scene == "normal")
    assert CPU.eval_steps_in(normal, "normal") == (3000, 3500, 4000) and CPU.eval_episodes == 10
    assert CPU.eval_steps_in(normal, "dim") == (4000,)
    # The first seeds of the two equal-trunk curves; every run trains to the declared budget.
    assert CPU.curve_steps(normal) == (2000, 3000, 4000) and normal.contender == "focal_cvae"
    assert {CPU.train_steps(r) for r in runs} == {4000}


def test_gpu_preset_is_the_papers_grid():
    assert set(GPU.tasks) == {"transfer_cube", "insertion"}
    assert (GPU.height, GPU.width, GPU.num_demos, GPU.eval_episodes) == (480, 640, 50, 50)
    assert GPU.steps == 100_000  # LeRobot ACT's default step count
    assert {"baseline", "baseline_mfa", "baseline_sat", "baseline_depth", "focal_cvae"} <= set(GPU.contenders)


def test_selection_and_errors():
    runs = SMOKE.runs(contenders=("focal_cvae",), scenes=("normal",))
    assert [(r.label, r.eval_scenes) for r in runs] == [
        ("focal_cvae", ("normal",)),
        ("focal_cvae~seed2000", ("normal",)),
    ]
    with pytest.raises(ValueError, match="must be one of"):
        get_preset("huge")


def test_cpu_policy_yaml_equals_the_cpu_preset():
    """configs/policy/focal_cvae_cpu.yaml and the cpu preset's focal_cvae are one configuration."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    train = draccus.parse(
        TrainPipelineConfig,
        args=["--dataset.repo_id=local/x", f"--config_path={root / 'configs/policy/focal_cvae_cpu.yaml'}"],
    )
    from_yaml = train.policy
    # The training run too: budget, batch and checkpoint spacing.
    assert (train.steps, train.batch_size) == (CPU.steps, CPU.batch_size)
    assert train.save_freq == CPU.steps // CPU.curve_points
    from_bench = _parse(CONTENDERS["focal_cvae"].train_flags(CPU)).policy
    # use_depth: the bench states it for its ablation rows; the YAML leaves it automatic (RGB-only works).
    ignored = {"pretrained_path", "repo_id", "tags", "license", "private", "use_depth"}
    differ = {
        name: (getattr(from_yaml, name), getattr(from_bench, name))
        for name in vars(from_bench)
        if name not in ignored and getattr(from_yaml, name) != getattr(from_bench, name)
    }
    assert not differ, f"focal_cvae_cpu.yaml vs the cpu preset (yaml, bench): {differ}"
    assert (from_bench.depth_downsample, from_bench.depth_backbone_stages) == (2, 3)
    assert from_bench.reconstruction_loss == "l1"
