"""`AlohaRGBDEnv`: gym-aloha's bimanual ViperX tasks with RGB-D cameras, scenes and phase metrics.

Physics, action handling and rewards are gym-aloha's own (`TransferCubeTask` / `InsertionTask` run by
dm_control's `control.Environment`); what differs:

- Only the configured cameras are rendered, at the configured size, colour and depth from one pass
  (`RGBDRenderer`), instead of gym-aloha's three 480x640 colour views on every step.
- The initial object pose goes through `reset(seed=..., options={"object_pose": ...})` instead of
  gym-aloha's module global `BOX_POSE`. Without a pose, `reset(seed=s)` samples gym-aloha's own pose for
  seed `s` (`gym_aloha.utils.sample_box_pose` / `sample_insertion_pose`).
- The scene is built by `scenes.build_model`; rendering can be switched off for fast physics replays.

Observation dict (H x W image size, one entry per camera `<cam>` of `cameras`):

    {
        "pixels": {"<cam>": uint8 (H, W, 3)},   # RGB
        "<cam>_depth": uint16 (H, W, 1),          # z-depth in mm, 0 = nothing within the depth range
        "intrinsics": {"<cam>": float32 (3, 3)},  # pinhole K at (H, W), for unprojecting depth (`intrinsics`)
        "agent_pos": float32 (14,),               # joint positions (grippers normalised 0 closed - 1 open)
        "velocity": float32 (14,),                # joint velocities (grippers normalised)
    }

With `render_observations=False` only "agent_pos" and "velocity" are present; `render_images()` renders
the image entries of the current state on demand. Joint order: left waist, shoulder, elbow,
forearm_roll, wrist_angle, wrist_rotate, gripper, then the same for the right arm.

`info` on reset and step: `is_success` (bool), `max_reward` (the episode's highest reward so far, 0-4)
and `phase` (number of the paper's phases reached so far, 0-3; see `phases`).
"""

from __future__ import annotations

import lerobot_focal.envs.headless_gl  # noqa: F401  (EGL on a headless machine, before MuJoCo loads)

# isort: split
import weakref
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from dm_control.mujoco import Physics
from dm_control.mujoco.wrapper import core
from dm_control.rl import control
from gym_aloha.constants import DT, START_ARM_POSE
from gym_aloha.tasks.sim import InsertionTask, TransferCubeTask
from gym_aloha.utils import sample_box_pose, sample_insertion_pose
from gymnasium import spaces

from lerobot_focal.constants import (
    ARM_QPOS_DIM,
    DEPTH_MAX_M,
    DEPTH_MIN_M,
    INSERTION,
    SUCCESS_REWARD,
    TRANSFER_CUBE,
)
from lerobot_focal.envs.configuration_aloha_rgbd import (
    ALOHA_DOF,
    ALOHA_FPS,
    CAMERAS,
    INTRINSICS_KEY,
    PIXELS_KEY,
    STATE_KEY,
    TASK_DESCRIPTIONS,
    VELOCITY_KEY,
    depth_key,
)
from lerobot_focal.envs.intrinsics import camera_intrinsics
from lerobot_focal.envs.phases import check_task, highest_phase
from lerobot_focal.envs.rendering import RGBDRenderer, depth_to_millimetres, mask_depth_range
from lerobot_focal.envs.scenes import build_model, corrupt_depth

POSE_SIZE = 7  # position (3) + quaternion (4) per free object
N_OBJECTS = {TRANSFER_CUBE: 1, INSERTION: 2}
SEED_SPACE = 2**31 - 1


class _PosedTaskMixin:
    """gym-aloha task that takes the objects' initial pose from `self.object_pose`, not `BOX_POSE`.

    Its `get_observation` returns the joint state only: rendering is the env's business.
    """

    object_pose: np.ndarray

    def initialize_episode(self, physics: Physics) -> None:
        with physics.reset_context():
            physics.named.data.qpos[:ARM_QPOS_DIM] = START_ARM_POSE
            np.copyto(physics.data.ctrl, START_ARM_POSE)
            physics.data.qpos[ARM_QPOS_DIM:] = self.object_pose
        # Skip the parents' `initialize_episode` (it reads BOX_POSE) but keep dm_control's base hook.
        self.after_step(physics)

    def get_observation(self, physics: Physics) -> dict[str, np.ndarray]:
        return {"qpos": self.get_qpos(physics), "qvel": self.get_qvel(physics)}


class _TransferCubeTask(_PosedTaskMixin, TransferCubeTask):
    """gym-aloha's transfer-cube task, its cube pose taken from `reset(options=...)`."""


class _InsertionTask(_PosedTaskMixin, InsertionTask):
    """gym-aloha's insertion task, its peg and socket poses taken from `reset(options=...)`."""


_TASK_CLASSES = {TRANSFER_CUBE: _TransferCubeTask, INSERTION: _InsertionTask}
_POSE_SAMPLERS = {
    TRANSFER_CUBE: sample_box_pose,
    INSERTION: lambda seed: np.concatenate(sample_insertion_pose(seed)),
}


def sample_object_poses(task: str, seed: int) -> np.ndarray:
    """Initial object poses of gym-aloha task id `task` for `seed`: (7 * objects,) float64, position and
    quaternion per object (cube; or peg then socket), from gym-aloha's own samplers seeded with `seed`.
    """
    check_task(task)
    return np.asarray(_POSE_SAMPLERS[task](seed), dtype=np.float64)


class AlohaRGBDEnv(gym.Env):
    """RGB-D ALOHA sim env (see the module docstring for observations and info)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": ALOHA_FPS}

    def __init__(
        self,
        task: str = TRANSFER_CUBE,
        *,
        scene: str = "normal",
        severity: float = 1.0,
        cameras: tuple[str, ...] | list[str] = ("top",),
        height: int = 480,
        width: int = 640,
        episode_length: int = 400,
        depth_min_m: float = DEPTH_MIN_M,
        depth_max_m: float = DEPTH_MAX_M,
        shadow_map_size: int | None = None,
        multisampling: int | None = None,
        render_observations: bool = True,
        render_mode: str = "rgb_array",
    ) -> None:
        """Build the scene's model and physics; the GL context is created on the first render.

        Args:
            task: "AlohaTransferCube-v0" or "AlohaInsertion-v0".
            scene: one of `configuration_aloha_rgbd.SCENES`.
            severity: in [0, 1], the scene's strength from `normal` (0) to the full scene (1).
            cameras: cameras to render, any of `configuration_aloha_rgbd.CAMERAS`.
            height, width: image size in pixels.
            episode_length: steps before the episode is truncated.
            depth_min_m, depth_max_m: depth working range in metres; outside it depth reads 0.
            shadow_map_size, multisampling: render quality, None = fitted to the image size.
            render_observations: False to step physics only (observations without images).
            render_mode: "rgb_array" (`render()` returns the first camera's last RGB frame).
        """
        super().__init__()
        check_task(task)
        cameras = tuple(cameras)
        unknown = [cam for cam in cameras if cam not in CAMERAS]
        if not cameras or unknown:
            raise ValueError(f"`cameras` must be names of {list(CAMERAS)}. Got {list(cameras)!r}.")
        if render_mode != "rgb_array":
            raise ValueError(f"`render_mode` must be 'rgb_array'. Got {render_mode!r}.")
        if episode_length < 1:
            raise ValueError(f"`episode_length` must be a positive step count. Got {episode_length!r}.")
        self.task = task
        self.task_description = TASK_DESCRIPTIONS[task]
        self.scene = scene
        self.cameras = cameras
        self.height, self.width = height, width
        self.depth_range_m = (depth_min_m, depth_max_m)
        self.render_observations = render_observations
        self.render_mode = render_mode
        self._max_episode_steps = episode_length

        model, self.look = build_model(
            task,
            scene,
            severity=severity,
            height=height,
            width=width,
            shadow_map_size=shadow_map_size,
            multisampling=multisampling,
        )
        self.physics = Physics.from_model(core.MjModel(model))
        self._task = _TASK_CLASSES[task]()
        self._task.object_pose = self.physics.data.qpos[ARM_QPOS_DIM:].copy()
        self._control = control.Environment(
            self.physics, self._task, time_limit=float("inf"), control_timestep=DT, flat_observation=False
        )
        self._renderer: RGBDRenderer | None = None
        self._renderer_finalizer: weakref.finalize | None = None
        self._depth_rng = np.random.default_rng(0)
        self._last_rgb: np.ndarray | None = None
        self._step_count = 0
        self._max_reward = 0

        # Each camera's pinhole intrinsics at the rendered size: static, in every observation.
        self.intrinsics = {cam: camera_intrinsics(self.model, cam, height, width) for cam in cameras}
        image_spaces: dict[str, spaces.Space] = {}
        if render_observations:
            image_spaces[INTRINSICS_KEY] = spaces.Dict(
                {cam: spaces.Box(-np.inf, np.inf, shape=(3, 3), dtype=np.float32) for cam in cameras}
            )
            image_spaces[PIXELS_KEY] = spaces.Dict(
                {cam: spaces.Box(0, 255, shape=(height, width, 3), dtype=np.uint8) for cam in cameras}
            )
            for cam in cameras:
                image_spaces[depth_key(cam)] = spaces.Box(0, 65535, shape=(height, width, 1), dtype=np.uint16)
        joint_space = spaces.Box(-np.inf, np.inf, shape=(ALOHA_DOF,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {**image_spaces, STATE_KEY: joint_space, VELOCITY_KEY: joint_space}
        )
        # gym-aloha's action bounds (joint targets in radians exceed them; it does not clip either).
        self.action_space = spaces.Box(low=-1, high=1, shape=(ALOHA_DOF,), dtype=np.float32)

    @property
    def model(self) -> mujoco.MjModel:
        """The raw MuJoCo model (read-only use: the renderer caches its settings)."""
        return self.physics.model.ptr

    @property
    def data(self) -> mujoco.MjData:
        """The raw MuJoCo data of the current state."""
        return self.physics.data.ptr

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode.

        Args:
            seed: seeds `np_random`; also picks gym-aloha's object pose for that seed.
            options: {"object_pose": (7,) cube pose or (14,) peg + socket poses, position then
                quaternion w-x-y-z} to place the objects explicitly. Other keys are ignored.
        """
        super().reset(seed=seed)
        # Draw the same numbers whatever the options and scene, so all scenes share one random stream.
        pose_seed = seed if seed is not None else int(self.np_random.integers(SEED_SPACE))
        self._depth_rng = np.random.default_rng(int(self.np_random.integers(SEED_SPACE)))
        pose = (options or {}).get("object_pose")
        expected = (N_OBJECTS[self.task] * POSE_SIZE,)
        if pose is None:
            pose = sample_object_poses(self.task, pose_seed)
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != expected:
            raise ValueError(
                f"`options['object_pose']` must have shape {expected} for {self.task}. Got {pose.shape}."
            )
        self._task.object_pose = pose
        self._control.reset()
        self._step_count = 0
        self._max_reward = 0
        return self._observation(), self._info(is_success=False)

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Apply one 14-D joint-position action for one control period (0.02 s)."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ALOHA_DOF,):
            raise ValueError(f"`action` must have shape ({ALOHA_DOF},). Got {action.shape}.")
        timestep = self._control.step(action)
        reward = float(timestep.reward)
        self._max_reward = max(self._max_reward, int(reward))
        self._step_count += 1
        terminated = reward >= SUCCESS_REWARD
        truncated = not terminated and self._step_count >= self._max_episode_steps
        return self._observation(), reward, terminated, truncated, self._info(is_success=terminated)

    def _info(self, *, is_success: bool) -> dict[str, Any]:
        return {
            "is_success": is_success,
            "max_reward": self._max_reward,
            "phase": highest_phase(self.task, self._max_reward),
        }

    def _observation(self) -> dict[str, Any]:
        obs: dict[str, Any] = {}
        if self.render_observations:
            obs.update(self.render_images())
            obs[INTRINSICS_KEY] = {cam: k.copy() for cam, k in self.intrinsics.items()}
        obs[STATE_KEY] = self._task.get_qpos(self.physics).astype(np.float32)
        obs[VELOCITY_KEY] = self._task.get_qvel(self.physics).astype(np.float32)
        return obs

    def render_images(self) -> dict[str, Any]:
        """Render every camera of the current state: {"pixels": {cam: rgb}, "<cam>_depth": depth mm}."""
        if self._renderer is None:  # lazily, in the process that renders (vector-env workers)
            self._renderer = RGBDRenderer(self.model, self.height, self.width, fog=self.look.fog)
            # Free the GL context when the env is collected (RGBDRenderer handles interpreter exit).
            self._renderer_finalizer = weakref.finalize(self, self._renderer.close)
            self._renderer_finalizer.atexit = False
        pixels, out = {}, {}
        for cam in self.cameras:
            rgb, depth_m = self._renderer.render_rgbd(self.data, cam)
            min_m, max_m = self.depth_range_m
            if self.look.depth_noise:  # the sensor model acts on what lies within the working range
                depth_m = corrupt_depth(
                    mask_depth_range(depth_m, min_m=min_m, max_m=max_m), self._depth_rng, self.look.severity
                )
            pixels[cam] = rgb
            out[depth_key(cam)] = depth_to_millimetres(depth_m, min_m=min_m, max_m=max_m)
        self._last_rgb = pixels[self.cameras[0]]
        return {PIXELS_KEY: pixels, **out}

    def render(self) -> np.ndarray:
        """RGB (H, W, 3) of the first camera at the current state (reuses the step's frame)."""
        if self._last_rgb is None or not self.render_observations:
            self.render_images()
        return self._last_rgb

    def close(self) -> None:
        if self._renderer_finalizer is not None:
            self._renderer_finalizer()
        self._renderer = self._renderer_finalizer = None
