"""The plugin through LeRobot's own entry points: discovery in a fresh interpreter and `lerobot-train`."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.cli import run_cli
from tests.policy.tiny import TINY_POLICY_FLAGS
from tests.policy.tiny_dataset import write_tiny_rgbd_dataset

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]


def _train_tiny(root: Path, repo_id: str, out_dir: Path, steps: int, *flags: str) -> Path:
    """`lerobot-train` of the tiny focal_cvae on a dataset, at batch 2; returns its last checkpoint."""
    cmd = [
        str(BIN / "lerobot-train"),
        *flags,
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        f"--output_dir={out_dir}",
        f"--steps={steps}",
        "--batch_size=2",
        "--num_workers=0",
        f"--save_freq={steps}",
        "--wandb.enable=false",
        *TINY_POLICY_FLAGS,
    ]
    proc = run_cli(cmd, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out_dir / "checkpoints" / "last" / "pretrained_model"


@pytest.mark.parametrize(
    "command",
    [
        ["lerobot-train", "--policy.type=focal_cvae", "--help"],
        ["lerobot-eval", "--env.type=aloha_rgbd", "--policy.type=focal_cvae", "--help"],
    ],
    ids=["train", "eval"],
)
def test_help_lists_every_focal_cvae_field(command):
    # LeRobot turns each config field's comment into argparse help, which %-formats it: a stray "%" in a
    # comment crashes `--help`.
    import dataclasses

    from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

    proc = run_cli([str(BIN / command[0]), *command[1:]], timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for field in dataclasses.fields(FocalCVAEConfig):
        if field.init:
            assert f"--policy.{field.name} " in proc.stdout, field.name
    if "--env.type=aloha_rgbd" in command:
        assert "--env.scene " in proc.stdout


def test_lerobot_discovers_the_plugin_in_a_fresh_interpreter():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.policies.factory import get_policy_class, make_policy_config\n"
        "assert 'focal_cvae' in PreTrainedConfig.get_known_choices()\n"
        "cls = get_policy_class('focal_cvae')\n"
        "cfg = make_policy_config('focal_cvae')\n"
        "print(cls.__module__, cls.__name__, type(cfg).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "lerobot_focal.policy.modeling_focal_cvae FocalCVAEPolicy FocalCVAEConfig" in out.stdout


@pytest.mark.slow
def test_lerobot_train_on_a_tiny_rgbd_dataset_then_load_the_checkpoint(tmp_path):
    root = tmp_path / "tiny_rgbd"
    write_tiny_rgbd_dataset(root, episodes=2, frames=16)
    # The CPU preset, shrunk by TINY_POLICY_FLAGS.
    preset = f"--config_path={REPO / 'configs' / 'policy' / 'focal_cvae_cpu.yaml'}"
    ckpt = _train_tiny(root, "local/tiny_rgbd", tmp_path / "train", 3, preset, "--log_freq=1")
    assert (ckpt / "model.safetensors").exists()

    # Load the checkpoint the way `--policy.path` does and predict a chunk on a dataset sample.
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    config = PreTrainedConfig.from_pretrained(ckpt)
    assert config.type == "focal_cvae" and config.depth_enabled
    assert config.optimizer_lr == 1e-4 and config.n_encoder_layers_without_mfa == 2  # from the preset
    policy = get_policy_class(config.type).from_pretrained(ckpt, config=config)
    pre, post = make_pre_post_processors(config, pretrained_path=str(ckpt))
    sample = LeRobotDataset("local/tiny_rgbd", root=root)[3]
    obs = {k: v for k, v in sample.items() if k.startswith("observation.")}
    policy.config.track_modality_attention = True  # off by default (the fast path)
    with torch.no_grad():
        chunk = policy.predict_action_chunk(pre(obs))
    assert chunk.shape == (1, 8, 14) and torch.isfinite(chunk).all()
    action = post(chunk[:, 0])
    assert action.shape == (1, 14)
    assert 0 < float(policy.last_modality_attention.depth[0]) < 1


@pytest.mark.slow
def test_lerobot_train_on_a_real_rig_recording_then_act(tmp_path):
    # A dataset shaped as `lerobot-record` writes one from a RealSense with use_depth=true beside an RGB
    # webcam: uint16 mm depth marked is_depth_map, the robot's joint names, no velocity, two frame sizes.
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from tests.policy.tiny_dataset import REAL_RIG_CAMERAS, REAL_RIG_JOINTS

    root = tmp_path / "rig"
    write_tiny_rgbd_dataset(
        root, repo_id="local/rig", cameras=REAL_RIG_CAMERAS, velocity=False, names=REAL_RIG_JOINTS
    )
    ckpt = _train_tiny(root, "local/rig", tmp_path / "train", 2)
    policy = get_policy_class("focal_cvae").from_pretrained(ckpt)
    assert policy.model.depth_of == {
        "observation.images.front": "observation.images.front_depth",
        "observation.images.wrist": None,
    }
    assert policy.config.velocity_feature is None
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    # What the robot returns: unbatched frames, uint8 colour (H, W, 3) and uint16 mm depth (H, W, 1).
    sample = LeRobotDataset("local/rig", root=root)[5]
    obs = {
        "observation.state": sample["observation.state"].numpy(),
        "observation.images.front": (sample["observation.images.front"].permute(1, 2, 0) * 255)
        .byte()
        .numpy(),
        "observation.images.front_depth": sample["observation.images.front_depth"][0, :, :, None]
        .round()
        .numpy()
        .astype("uint16"),
        "observation.images.wrist": (sample["observation.images.wrist"].permute(1, 2, 0) * 255)
        .byte()
        .numpy(),
    }
    obs["observation.images.front_depth"][:4, :4] = 0  # holes: no measurement
    # LeRobot's own robot-side conversion (what lerobot-record / lerobot-rollout call before the policy).
    from lerobot.policies.utils import prepare_observation_for_inference

    obs = prepare_observation_for_inference(obs, torch.device("cpu"), task="transfer the cube")
    policy.reset()
    with torch.no_grad():
        action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, 14) and torch.isfinite(action).all()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (
            ["--policy.chunk_size=10", "--policy.n_action_steps=20"],
            "`n_action_steps` must be <= `chunk_size` (a call predicts chunk_size actions); leave it "
            "unset to execute the whole chunk. Got n_action_steps=20, chunk_size=10.",
        ),
        (
            ["--policy.temporal_ensemble_coeff=0.01", "--policy.n_action_steps=5"],
            "`n_action_steps` must be 1 with temporal ensembling (the policy is queried every step). "
            "Got n_action_steps=5, temporal_ensemble_coeff=0.01.",
        ),
        (["--policy.depth_downsample=0"], "`depth_downsample` must be >= 1. Got 0."),
    ],
    ids=["n_action_steps>chunk_size", "temporal_ensembling", "depth_downsample=0"],
)
def test_lerobot_train_prints_why_the_policy_config_is_invalid(flags, expected):
    # draccus turns our ValueError into "Couldn't instantiate class FocalCVAEConfig ..." and LeRobot
    # prints only that; the reason must still reach the terminal. Fails before any dataset is read.
    cmd = [
        str(BIN / "lerobot-train"),
        "--policy.type=focal_cvae",
        "--dataset.repo_id=local/x",
        "--policy.push_to_hub=false",
        *flags,
    ]
    proc = run_cli(cmd, timeout=300)
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0, output[-3000:]
    assert expected in output, output[-3000:]
