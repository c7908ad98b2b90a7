"""Dataset views for ACT: RGB-only and depth-as-RGB copies of a real (tiny) RGB-D LeRobotDataset."""

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_focal.bench.run.datasets import ensure_view, repo_id_for, view_root
from lerobot_focal.envs.depth_codec import depth_to_rgb8
from tests.policy.tiny_dataset import write_tiny_rgbd_dataset


@pytest.mark.slow
def test_views_keep_the_episodes_and_encode_depth_like_the_env(tmp_path):
    recording = tmp_path / "demo"
    write_tiny_rgbd_dataset(recording, episodes=2, frames=12, hw=(48, 64))
    source = LeRobotDataset(repo_id_for(recording), root=recording)

    rgb = LeRobotDataset(repo_id_for(view_root(recording, "rgb")), root=ensure_view(recording, "rgb"))
    assert "observation.images.top_depth" not in rgb.meta.features
    assert rgb.meta.total_episodes == 2 and len(rgb) == len(source)
    assert torch.equal(rgb[5]["observation.images.top"], source[5]["observation.images.top"])

    view_path = ensure_view(recording, "depth_rgb")
    assert ensure_view(recording, "depth_rgb") == view_path  # built once
    depth_rgb = LeRobotDataset(repo_id_for(view_path), root=view_path)
    assert tuple(depth_rgb.meta.features["observation.images.top_depth"]["shape"]) == (48, 64, 3)
    assert not depth_rgb.meta.depth_keys  # an ordinary colour stream for ACT
    for index in (0, 17):
        got = depth_rgb[index]["observation.images.top_depth"]  # (3, H, W) in [0, 1]
        expected = depth_to_rgb8(source[index]["observation.images.top_depth"].permute(1, 2, 0).numpy())
        err = np.abs(got.permute(1, 2, 0).numpy() * 255 - expected)
        assert err.mean() < 2.0 and np.median(err) <= 1.0  # video compression of a smooth code
        assert torch.allclose(depth_rgb[index]["action"], source[index]["action"])
    assert recording.joinpath("meta", "info.json").exists()  # the recording itself is untouched
