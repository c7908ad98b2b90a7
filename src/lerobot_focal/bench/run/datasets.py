"""Demonstrations of the benchmark and the dataset views the contenders train on.

The RGB-D recording comes from `lerobot-focal-record-sim` (resumable by itself). LeRobot's ACT cannot read
its 1-channel depth stream, so ACT trains on views of the same episodes:

- `rgb`: the depth streams removed with LeRobot's `dataset_tools.remove_feature` (videos copied as is);
- `depth_rgb`: each depth stream re-encoded as a 3-channel colour video (`envs.depth_codec`), written
  with LeRobot's own `LeRobotDataset.create` / `add_frame` / `save_episode` / `finalize`.

Views are built in a sibling `.partial` folder and renamed when complete, so an interrupted build is
started again instead of being mistaken for a finished one; the recording itself is never modified.
"""

import logging
import shutil
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from lerobot_focal.bench.contenders import DatasetView
from lerobot_focal.constants import DEPTH_SUFFIX
from lerobot_focal.envs.depth_codec import depth_to_rgb8
from lerobot_focal.video_backend import quiet_backend_probe, video_backend

logger = logging.getLogger(__name__)


def repo_id_for(root: Path) -> str:
    """The repo id we give a local dataset folder (it only names it; nothing is downloaded)."""
    return f"local/{root.name}"


def view_root(recording: Path, view: DatasetView) -> Path:
    return recording if view == "rgbd" else recording.with_name(f"{recording.name}_{view}")


def ensure_view(recording: Path, view: DatasetView) -> Path:
    """Build the `view` of `recording` unless it exists; returns its root."""
    if view == "rgbd":
        return recording
    dst = view_root(recording, view)
    if (dst / "meta" / "info.json").exists():
        return dst
    partial = dst.with_name(dst.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # our own half-built view from an interrupted run, never user data
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = LeRobotDataset(repo_id_for(recording), root=recording, video_backend=video_backend())
    depth_keys = [k for k in source.meta.video_keys if k.endswith(DEPTH_SUFFIX)]
    if not depth_keys:
        raise ValueError(f"{recording} has no `<cam>_depth` stream to build the {view!r} view from.")
    if view == "rgb":
        from lerobot.datasets.dataset_tools import remove_feature

        with quiet_backend_probe():  # it opens its result without a backend; we never decode through it
            remove_feature(source, depth_keys, output_dir=partial, repo_id=repo_id_for(dst))
    else:
        _write_depth_rgb_view(source, depth_keys, partial, repo_id_for(dst))
    partial.rename(dst)
    return dst


def _write_depth_rgb_view(source, depth_keys: list[str], root: Path, repo_id: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {k: dict(v) for k, v in source.meta.features.items() if k not in _DEFAULT_KEYS}
    for key in depth_keys:
        h, w, _ = features[key]["shape"]
        features[key] = {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
    # Read BLOCK consecutive frames per item through LeRobot's delta_timestamps: one video seek per block
    # instead of one per frame (docs/benchmarks/log.md has the measured difference).
    fps = source.meta.fps
    blocks = LeRobotDataset(
        source.repo_id,
        root=source.root,
        delta_timestamps={k: [i / fps for i in range(_BLOCK)] for k in features},
        video_backend=video_backend(),
    )
    view = LeRobotDataset.create(
        repo_id, fps=fps, features=features, root=root, use_videos=True, video_backend=video_backend()
    )
    for ep in tqdm(range(source.meta.total_episodes), desc=f"depth-as-RGB view {root.name}", unit="episode"):
        start = int(source.meta.episodes["dataset_from_index"][ep])
        stop = int(source.meta.episodes["dataset_to_index"][ep])
        for first in range(start, stop, _BLOCK):
            item = blocks[first]
            for j in range(min(_BLOCK, stop - first)):
                frame = {"task": item["task"]}
                for key, ft in features.items():
                    value = item[key][j]
                    if ft["dtype"] == "video":
                        hwc = value.permute(1, 2, 0).numpy()  # (H, W, C)
                        if key in depth_keys:
                            frame[key] = depth_to_rgb8(hwc)
                        else:
                            frame[key] = (hwc * 255).round().clip(0, 255).astype(np.uint8)
                    else:
                        frame[key] = value.numpy() if isinstance(value, torch.Tensor) else value
                view.add_frame(frame)
        view.save_episode()
    view.finalize()


_BLOCK = 50
_DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
