"""Render screened scripted demonstrations in the `aloha_rgbd` env and write them as LeRobotDataset v3.

Every episode is written with LeRobot's own API (`LeRobotDataset.create` / `add_frame` / `save_episode`
/ `finalize`) into a dataset of its own, a *shard*; `store.RecordingStore` commits shards atomically
and merges them with LeRobot's `aggregate_datasets`, which is what makes a recording resumable after a
kill at any moment and lets several processes record at once.

Features (H x W = the requested size, one RGB-D pair per camera `<cam>`):

| key                              | dtype   | shape      | content                                   |
| -------------------------------- | ------- | ---------- | ----------------------------------------- |
| `observation.state`              | float32 | (14,)      | joint positions, grippers normalised      |
| `observation.velocity`           | float32 | (14,)      | joint velocities                          |
| `action`                         | float32 | (14,)      | joint-position targets                    |
| `observation.images.<cam>`       | video   | (H, W, 3)  | RGB                                       |
| `observation.images.<cam>_depth` | video   | (H, W, 1)  | depth map, uint16 mm in, `is_depth_map`   |

Depth is quantised by LeRobot to 12-bit logarithmic codes and stored losslessly (HEVC Main 12); we set
the quantiser's range to the env's depth range with `depth_min = 0`, so that 0 ("no measurement") reads
back as exactly 0 and the 4096 codes cover only depths the env can report.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gym_aloha.constants import JOINTS
from lerobot.configs.video import DepthEncoderConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from lerobot_focal.constants import DEPTH_MAX_M, SUCCESS_REWARD, TASK_IDS
from lerobot_focal.demos.rollout import EPISODE_LENGTH, TASKS, DemoGenerator
from lerobot_focal.envs.configuration_aloha_rgbd import (
    ALOHA_FPS,
    CAMERAS,
    OBS_VELOCITY,
    PIXELS_KEY,
    SCENES,
    STATE_KEY,
    TASK_DESCRIPTIONS,
    VELOCITY_KEY,
    depth_key,
)
from lerobot_focal.video_backend import video_backend

logger = logging.getLogger(__name__)

ROBOT_TYPE = "aloha"
IMAGE_NAMES = ["height", "width", "channels"]


@dataclass(frozen=True)
class RecordingSpec:
    """What a recording contains; two recordings with equal specs can be appended to each other.

    Attributes:
        task: "transfer_cube" or "insertion".
        scene: one of the env's scenes.
        cameras: cameras of the gym-aloha scene, each recorded as RGB and depth.
        height, width: image size in pixels.
        seed: first seed tried; episode k is the k-th seed from `seed` on whose scripted demo succeeds.
        episode_length: frames per episode (control steps, 50 Hz).
        severity: the scene's strength in [0, 1] (the env's `severity`; 1 = the scene as named).
    """

    task: str
    scene: str
    cameras: tuple[str, ...]
    height: int
    width: int
    seed: int = 0
    episode_length: int = EPISODE_LENGTH
    severity: float = 1.0

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"`task` must be one of {sorted(TASKS)}. Got {self.task!r}.")
        if self.scene not in SCENES:
            raise ValueError(f"`scene` must be one of {list(SCENES)}. Got {self.scene!r}.")
        unknown = [cam for cam in self.cameras if cam not in CAMERAS]
        if not self.cameras or unknown or len(set(self.cameras)) != len(self.cameras):
            raise ValueError(
                f"`cameras` must be distinct names of {list(CAMERAS)}. Got {list(self.cameras)!r}."
            )
        for name in ("height", "width", "episode_length"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"`{name}` must be a positive integer. Got {value!r}.")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"`seed` must be a non-negative integer. Got {self.seed!r}.")
        if not 0.0 <= self.severity <= 1.0:
            raise ValueError(f"`severity` must lie in [0, 1]. Got {self.severity!r}.")

    @property
    def env_task(self) -> str:
        return TASK_IDS[self.task]

    @property
    def description(self) -> str:
        """Task string stored with every frame (the env's, so eval and training agree)."""
        return TASK_DESCRIPTIONS[self.env_task]

    def as_json(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "scene": self.scene,
            "cameras": list(self.cameras),
            "height": self.height,
            "width": self.width,
            "seed": self.seed,
            "episode_length": self.episode_length,
            "severity": self.severity,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RecordingSpec:
        return cls(**{**data, "cameras": tuple(data["cameras"])})


def build_features(cameras: tuple[str, ...], height: int, width: int) -> dict[str, dict]:
    """LeRobotDataset features of a recording (see the module docstring)."""
    joint_feature = {"dtype": "float32", "shape": (len(JOINTS),), "names": list(JOINTS)}
    features: dict[str, dict] = {
        OBS_STATE: dict(joint_feature),
        OBS_VELOCITY: dict(joint_feature),
        ACTION: dict(joint_feature),
    }
    for cam in cameras:
        features[f"{OBS_IMAGES}.{cam}"] = {
            "dtype": "video",
            "shape": (height, width, 3),
            "names": IMAGE_NAMES,
        }
        features[f"{OBS_IMAGES}.{depth_key(cam)}"] = {
            "dtype": "video",
            "shape": (height, width, 1),
            "names": IMAGE_NAMES,
            "info": {"is_depth_map": True, "depth_unit": "mm"},
        }
    return features


def depth_encoder() -> DepthEncoderConfig:
    """LeRobot's depth encoder (HEVC Main 12, lossless) with the quantiser fitted to the env's range."""
    # x265 logs every encoder start at info level; keep its errors only.
    return DepthEncoderConfig(
        depth_min=0.0, depth_max=DEPTH_MAX_M, extra_options={"x265-params": "lossless=1:log-level=error"}
    )


def depth_quantisation_step_mm(depth_mm: np.ndarray, encoder: DepthEncoderConfig | None = None) -> np.ndarray:
    """Width in mm of the 12-bit quantisation cell containing each depth (the read-back error is <= 1/2).

    Args:
        depth_mm: depths in millimetres, any shape.
        encoder: the depth encoder used to write them (default: `depth_encoder()`).

    Returns:
        Array of the same shape: cell width in mm at that depth.
    """
    from lerobot.datasets.depth_utils import DEPTH_QMAX

    encoder = encoder or depth_encoder()
    depth_m = np.asarray(depth_mm, dtype=np.float64) / 1000.0
    if encoder.use_log:
        log_span = np.log((encoder.depth_max + encoder.shift) / (encoder.depth_min + encoder.shift))
        return 1000.0 * (depth_m + encoder.shift) * log_span / DEPTH_QMAX
    return np.full_like(depth_m, 1000.0 * (encoder.depth_max - encoder.depth_min) / DEPTH_QMAX)


def write_intrinsics(spec: RecordingSpec, root: Path) -> Path:
    """`<root>/meta/camera_intrinsics.json`: each depth stream's pinhole intrinsics at the recorded size
    (`envs.intrinsics`), so that a depth frame of the dataset can be unprojected."""
    from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv
    from lerobot_focal.envs.intrinsics import INTRINSICS_FILE, intrinsics_record

    env = AlohaRGBDEnv(
        task=spec.env_task,
        cameras=spec.cameras,
        height=spec.height,
        width=spec.width,
        render_observations=False,
    )
    record = intrinsics_record(
        env.intrinsics, spec.height, spec.width, lambda cam: f"{OBS_IMAGES}.{depth_key(cam)}"
    )
    env.close()
    path = Path(root) / "meta" / INTRINSICS_FILE
    text = json.dumps(record, indent=2) + "\n"
    if not path.exists() or path.read_text() != text:  # a finished recording is left untouched
        path.write_text(text)
    return path


class EpisodeRecorder:
    """Renders demonstrations of one `RecordingSpec` and writes each into a one-episode shard."""

    def __init__(self, spec: RecordingSpec) -> None:
        from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv

        self.spec = spec
        self.features = build_features(spec.cameras, spec.height, spec.width)
        self.generator = DemoGenerator(spec.task)
        self.env = AlohaRGBDEnv(
            task=spec.env_task,
            scene=spec.scene,
            severity=spec.severity,
            cameras=spec.cameras,
            height=spec.height,
            width=spec.width,
            episode_length=spec.episode_length,
            depth_max_m=DEPTH_MAX_M,  # the env's range: depth beyond it reads 0, so no codes are wasted
        )

    def close(self) -> None:
        self.env.close()

    def record(self, seed: int, shard_root: Path, repo_id: str) -> int:
        """Replays the scripted demo of `seed` with rendering and writes it to a new dataset at `shard_root`.

        Args:
            seed: a seed whose screened demo succeeded.
            shard_root: directory of the new one-episode dataset (must not exist).
            repo_id: repo id stored in the shard's metadata.

        Returns:
            The highest reward of the rendered replay (always `SUCCESS_REWARD`).

        Raises:
            RuntimeError: if the rendered replay does not reach the reward the screening reached, which
                would mean the physics is not deterministic across the two replays.
        """
        demo = self.generator(seed, self.spec.episode_length)
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=ALOHA_FPS,
            features=self.features,
            root=shard_root,
            robot_type=ROBOT_TYPE,
            use_videos=True,
            video_backend=video_backend(),
            depth_encoder=depth_encoder(),
            # Encode while rendering instead of writing PNGs first. The queue holds a whole episode,
            # so LeRobot's streaming encoder never drops a frame however slow the encoder is.
            streaming_encoding=True,
            encoder_queue_maxsize=self.spec.episode_length + 1,
        )
        try:
            obs, info = self.env.reset(seed=seed, options={"object_pose": demo.object_poses})
            for action in demo.actions:
                dataset.add_frame(self._frame(obs, action))
                obs, _, _, _, info = self.env.step(action)
            if info["max_reward"] != demo.max_reward or demo.max_reward < SUCCESS_REWARD:
                raise RuntimeError(
                    f"Seed {seed}: the rendered replay reached reward {info['max_reward']}, the screening "
                    f"{demo.max_reward}; both replays must be identical (deterministic physics)."
                )
            dataset.save_episode()
        finally:
            dataset.finalize()
        return int(info["max_reward"])

    def _frame(self, obs: dict[str, Any], action: np.ndarray) -> dict[str, Any]:
        frame: dict[str, Any] = {
            OBS_STATE: np.asarray(obs[STATE_KEY], dtype=np.float32),
            OBS_VELOCITY: np.asarray(obs[VELOCITY_KEY], dtype=np.float32),
            ACTION: np.asarray(action, dtype=np.float32),
            "task": self.spec.description,
        }
        for cam in self.spec.cameras:
            frame[f"{OBS_IMAGES}.{cam}"] = obs[PIXELS_KEY][cam]
            frame[f"{OBS_IMAGES}.{depth_key(cam)}"] = obs[depth_key(cam)]
        return frame
