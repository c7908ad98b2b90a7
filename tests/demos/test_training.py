"""A recording trains with LeRobot's CLIs: focal_cvae on RGB-D, ACT on an RGB-only copy.

LeRobot's ACT builds one 3-channel ResNet for every visual feature and fails on the 1-channel depth
stream, so ACT users first make an RGB-only copy with LeRobot's own `lerobot-edit-dataset`
(`remove_feature`); the recording itself is left as it is.
"""

import subprocess
import sys
from pathlib import Path

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from tests.cli import run_cli
from tests.demos.conftest import REPO_ID, snapshot

BIN = Path(sys.executable).parent
TRAIN_ARGS = [
    "--policy.push_to_hub=false",
    "--policy.device=cpu",
    "--steps=2",
    "--batch_size=2",
    "--num_workers=0",
    "--save_freq=2",
    "--wandb.enable=false",
]


def _run(args: list[str], timeout: int = 300) -> subprocess.CompletedProcess:
    result = run_cli(args, timeout=timeout)
    assert result.returncode == 0, result.stderr[-4000:]
    return result


@pytest.mark.slow
def test_act_trains_on_an_rgb_only_copy(tiny_recording, tmp_path):
    before = snapshot(tiny_recording.root)
    rgb_root = tmp_path / "rgb_only"
    _run(
        [
            str(BIN / "lerobot-edit-dataset"),
            f"--repo_id={REPO_ID}",
            f"--root={tiny_recording.root}",
            f"--new_repo_id={REPO_ID}_rgb",
            f"--new_root={rgb_root}",
            "--operation.type=remove_feature",
            "--operation.feature_names=['observation.images.top_depth']",
        ]
    )
    assert snapshot(tiny_recording.root) == before
    rgb = LeRobotDataset(f"{REPO_ID}_rgb", root=rgb_root)
    assert rgb.meta.video_keys == ["observation.images.top"] and rgb.meta.depth_keys == []
    assert rgb.num_episodes == 2

    out = tmp_path / "act"
    _run(
        [
            str(BIN / "lerobot-train"),
            f"--dataset.repo_id={REPO_ID}_rgb",
            f"--dataset.root={rgb_root}",
            "--policy.type=act",
            "--policy.pretrained_backbone_weights=null",
            f"--output_dir={out}",
            *TRAIN_ARGS,
        ]
    )
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").exists()


@pytest.mark.slow
def test_act_cannot_read_the_depth_stream(tiny_recording, tmp_path):
    result = run_cli(
        [
            str(BIN / "lerobot-train"),
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={tiny_recording.root}",
            "--policy.type=act",
            "--policy.pretrained_backbone_weights=null",
            f"--output_dir={tmp_path / 'act_depth'}",
            *TRAIN_ARGS,
        ],
        timeout=300,
    )
    assert result.returncode != 0
    assert "expected input[2, 1, 48, 64] to have 3 channels" in result.stderr


@pytest.mark.slow
def test_focal_cvae_trains_on_the_rgbd_recording(tiny_recording, tmp_path):
    out = tmp_path / "focal_cvae"
    _run(
        [
            str(BIN / "lerobot-train"),
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={tiny_recording.root}",
            "--policy.type=focal_cvae",
            f"--output_dir={out}",
            *TRAIN_ARGS,
        ]
    )
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").exists()
