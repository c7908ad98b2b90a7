"""A tiny RGB-D LeRobotDataset written with LeRobot's own writer (for the CLI tests).

Frames are smooth synthetic images and a depth plane with a box on it (uint16 mm, with a few invalid
zero pixels), so the dataset exercises the same features, encoders and depth quantisation as a real
recording, only faster.
"""

from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

JOINTS = [
    f"{side}_{j}"
    for side in ("left", "right")
    for j in ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper")
]


# A real bimanual rig as LeRobot records it: joint names of a robot's `observation.state` (no velocity),
# an RGB-D front camera (RealSense with use_depth) and an RGB-only wrist webcam of another size.
REAL_RIG_JOINTS = [f"{side}_{j}.pos" for side in ("left", "right") for j in ("shoulder_pan", "shoulder_lift",
    "elbow_flex", "wrist_flex", "wrist_roll", "wrist_yaw", "gripper")]  # fmt: skip
REAL_RIG_CAMERAS = {"front": ((96, 128), True), "wrist": ((64, 96), False)}


def write_tiny_rgbd_dataset(
    root: Path,
    *,
    repo_id: str = "local/tiny_rgbd",
    episodes: int = 2,
    frames: int = 20,
    hw=(96, 128),
    depth: bool = True,
    cameras: dict[str, tuple[tuple[int, int], bool]] | None = None,
    velocity: bool = True,
    names: list[str] = JOINTS,
) -> LeRobotDataset:
    """Write the dataset; `cameras` maps a camera name to ((H, W), has depth), default {"top": (hw, depth)}."""
    cameras = cameras or {"top": (hw, depth)}
    features = {
        "observation.state": {"dtype": "float32", "shape": (14,), "names": names},
        "action": {"dtype": "float32", "shape": (14,), "names": names},
    }
    if velocity:
        features["observation.velocity"] = {"dtype": "float32", "shape": (14,), "names": names}
    for cam, ((h, w), has_depth) in cameras.items():
        features[f"observation.images.{cam}"] = {
            "dtype": "video",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        if has_depth:
            features[f"observation.images.{cam}_depth"] = {
                "dtype": "video",
                "shape": (h, w, 1),
                "names": ["height", "width", "channels"],
                "info": {"is_depth_map": True, "depth_unit": "mm"},
            }
    dataset = LeRobotDataset.create(repo_id, fps=50, features=features, root=root, use_videos=True)
    rng = np.random.default_rng(0)
    for ep in range(episodes):
        for t in range(frames):
            frame = {
                "observation.state": rng.normal(size=14).astype(np.float32),
                "action": rng.normal(size=14).astype(np.float32),
                "task": "transfer the cube",
            }
            if velocity:
                frame["observation.velocity"] = rng.normal(size=14).astype(np.float32)
            for cam, ((h, w), has_depth) in cameras.items():
                yy, xx = np.mgrid[0:h, 0:w]
                cx = int(w * (0.3 + 0.4 * t / frames))
                box = (np.abs(xx - cx) < w // 8) & (np.abs(yy - h // 2) < h // 8)
                rgb = np.stack([xx * 255 // w, yy * 255 // h, np.full_like(xx, 40 * ep)], -1).astype(np.uint8)
                rgb[box] = (200, 30, 30)
                frame[f"observation.images.{cam}"] = rgb
                if has_depth:
                    d = np.full((h, w, 1), 1000, np.uint16)
                    d[box] = 950
                    d[:2, :2] = 0  # no measurement
                    frame[f"observation.images.{cam}_depth"] = d
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()
    return dataset
