"""LeRobot env config `aloha_rgbd`: gym-aloha's bimanual tasks with RGB-D cameras and appearance scenes.

Registered as env type ``aloha_rgbd``, so ``lerobot-eval --env.type=aloha_rgbd --env.task=AlohaInsertion-v0
--env.scene=dim`` works once the plugin is installed. This module imports neither MuJoCo nor gym-aloha:
LeRobot imports it while parsing the command line; the env itself is built in `create_envs`.

Features the config declares (env key -> policy key; shapes for the default camera `top` at H x W):

| env key       | policy key                        | env value                | policy sees           |
| ------------- | --------------------------------- | ------------------------ | --------------------- |
| `pixels/top`  | `observation.images.top`          | uint8 (H, W, 3)          | float (B, 3, H, W), [0, 1] |
| `top_depth`   | `observation.images.top_depth`    | uint16 (H, W, 1), mm     | float (B, 1, H, W), mm     |
| `agent_pos`   | `observation.state`               | float32 (14,) joint pos  | (B, 14)               |
| `velocity`    | `observation.velocity`            | float32 (14,) joint vel  | (B, 14)               |
| `action`      | `action`                          | float32 (14,)            | (B, 14)               |

LeRobot's `preprocess_observation` turns `pixels/<cam>` into `observation.images.<cam>` and passes the
other top-level arrays through as `observation.<key>`; the env preprocessor of `get_env_processors()`
then moves `observation.<cam>_depth` to `observation.images.<cam>_depth`, channel-first.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from lerobot_focal.constants import (
    DEPTH_MAX_M,
    DEPTH_MIN_M,
    DEPTH_SUFFIX,
    INSERTION,
    OBS_VELOCITY,
    TASKS,
    TRANSFER_CUBE,
)
from lerobot_focal.envs.phases import check_task
from lerobot_focal.errors import ConfigError, one_line_config_errors

one_line_config_errors()  # lerobot-eval --env.<field>=<bad value>: one line, not a traceback

if TYPE_CHECKING:
    import gymnasium as gym
    from lerobot.processor import PolicyProcessorPipeline

# Env observation keys (see the table above).
STATE_KEY = "agent_pos"
VELOCITY_KEY = "velocity"
PIXELS_KEY = "pixels"
# Each camera's pinhole intrinsics, as LeRobot's LIBERO depth PR (huggingface/lerobot#4709) delivers them.
INTRINSICS_KEY = "intrinsics"

SCENES = ("normal", "dim", "overexposed", "shadow", "background_color", "camouflage", "depth_noise")
# Every camera of gym-aloha's scene (scene.xml and the two arm files).
CAMERAS = ("top", "angle", "front_close", "left_pillar", "right_pillar", "left_wrist", "right_wrist")
# gym-aloha's control rate: DT = 0.02 s.
ALOHA_FPS = 50
# 7 joints per arm: waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate, gripper.
ALOHA_DOF = 14
# uint16 millimetres cannot hold more than 65.535 m.
MAX_DEPTH_MM = 65535

TASK_DESCRIPTIONS = {
    TRANSFER_CUBE: "Pick up the cube with the right arm and hand it over to the left arm.",
    INSERTION: "Pick up the peg and the socket with one arm each and insert the peg into the socket.",
}


def depth_key(camera: str) -> str:
    """Env observation key of `camera`'s depth map, e.g. "top" -> "top_depth"."""
    return f"{camera}{DEPTH_SUFFIX}"


@EnvConfig.register_subclass("aloha_rgbd")
@dataclass
class AlohaRGBDEnvConfig(EnvConfig):
    """gym-aloha transfer cube / insertion with colour + depth cameras and perception-deficiency scenes.

    The default size is LeRobot's `aloha` env's 480 x 640; the presets in `configs/env/` also give
    120 x 160 (a sixteenth of the pixels: it renders much faster), what the project's demos are recorded at.
    """

    # gym-aloha task id: "AlohaTransferCube-v0" or "AlohaInsertion-v0".
    task: str | None = TRANSFER_CUBE
    # Appearance variant: normal, dim, overexposed, shadow, background_color, camouflage or depth_noise
    # (lerobot_focal.envs.scenes says what each one changes).
    scene: str = "normal"
    # The scene's strength in [0, 1]: 0 renders `normal`, 1 the scene as described in envs.scenes, values
    # in between move every edited setting linearly between the two (`normal` has no dial).
    severity: float = 1.0
    # Cameras rendered every step, each as RGB and depth, any of: top, angle, front_close, left_pillar,
    # right_pillar, left_wrist, right_wrist.
    cameras: tuple[str, ...] = ("top",)
    # Control rate, gym-aloha's 50 Hz (the only valid value).
    fps: int = ALOHA_FPS
    # Steps per episode (8 s at 50 Hz); the episode ends earlier on success.
    episode_length: int = 400
    # Rendered frame height in pixels (a policy is evaluated at the size it was trained at).
    observation_height: int = 480
    # Rendered frame width in pixels.
    observation_width: int = 640
    # Depth outside [depth_min_m, depth_max_m] (metres, along the optical axis) reads 0 = no measurement,
    # as a real sensor's working range; the far plane (nothing hit) is always outside it.
    depth_min_m: float = DEPTH_MIN_M
    # The far end of that working range, metres.
    depth_max_m: float = DEPTH_MAX_M
    # Deliver each depth map as an 8-bit 3-channel image in [0, 1] (`envs.depth_codec`) instead of
    # millimetres: how LeRobot's ACT, which reads only 3-channel images, gets depth in the "ACT + depth"
    # baseline. The benchmark's depth-as-RGB dataset view uses the same encoding.
    depth_as_rgb: bool = False
    # Render quality. Shadow-map side in texels; None = fitted to the image (next power of two of
    # 4 x the longer side, within 512-4096: 1024 at 120x160, gym-aloha's 4096 at 480x640).
    shadow_map_size: int | None = None
    # Multisample anti-aliasing samples; None = 0 below 480 px (it more than doubles the CPU render
    # time at small sizes) and gym-aloha's 4 from 480 px up.
    multisampling: int | None = None
    # gym's render mode; only "rgb_array" (offscreen frames) is supported.
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            check_task(self.task)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        if self.scene not in SCENES:
            raise ConfigError(f"`scene` must be one of {list(SCENES)}. Got {self.scene!r}.")
        if not 0.0 <= self.severity <= 1.0:
            raise ConfigError(
                f"`severity` must lie in [0, 1] (0: the normal scene, 1: the scene at full strength). "
                f"Got {self.severity!r}."
            )
        self.cameras = tuple(self.cameras)
        if not self.cameras:
            raise ConfigError(f"`cameras` must name at least one camera. Valid choices: {list(CAMERAS)}.")
        unknown = [cam for cam in self.cameras if cam not in CAMERAS]
        if unknown or len(set(self.cameras)) != len(self.cameras):
            raise ConfigError(
                f"`cameras` must be distinct names of {list(CAMERAS)}. Got {list(self.cameras)!r}."
            )
        if self.fps != ALOHA_FPS:
            raise ConfigError(f"`fps` must be gym-aloha's control rate {ALOHA_FPS}. Got {self.fps!r}.")
        if self.episode_length < 1:
            raise ConfigError(f"`episode_length` must be a positive step count. Got {self.episode_length!r}.")
        if self.observation_height < 1 or self.observation_width < 1:
            raise ConfigError(
                "`observation_height` and `observation_width` must be positive. "
                f"Got {self.observation_height!r} x {self.observation_width!r}."
            )
        if not 0 <= self.depth_min_m < self.depth_max_m <= MAX_DEPTH_MM / 1000:
            raise ConfigError(
                f"`depth_min_m` and `depth_max_m` must satisfy 0 <= min < max <= {MAX_DEPTH_MM / 1000} m "
                f"(uint16 mm). Got {self.depth_min_m!r} and {self.depth_max_m!r}."
            )
        if self.shadow_map_size is not None and self.shadow_map_size < 1:
            raise ConfigError(f"`shadow_map_size` must be positive or None. Got {self.shadow_map_size!r}.")
        if self.multisampling is not None and self.multisampling < 0:
            raise ConfigError(f"`multisampling` must be >= 0 or None. Got {self.multisampling!r}.")
        if self.render_mode != "rgb_array":
            raise ConfigError(f"`render_mode` must be 'rgb_array'. Got {self.render_mode!r}.")
        self.features, self.features_map = self._build_features()

    def _build_features(self) -> tuple[dict[str, PolicyFeature], dict[str, str]]:
        """Features (env keys, channel-last image shapes) and their policy keys, one RGB-D pair per camera."""
        hw = (self.observation_height, self.observation_width)
        features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ALOHA_DOF,)),
            STATE_KEY: PolicyFeature(type=FeatureType.STATE, shape=(ALOHA_DOF,)),
            VELOCITY_KEY: PolicyFeature(type=FeatureType.STATE, shape=(ALOHA_DOF,)),
        }
        features_map = {ACTION: ACTION, STATE_KEY: OBS_STATE, VELOCITY_KEY: OBS_VELOCITY}
        for cam in self.cameras:
            features[f"{PIXELS_KEY}/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=(*hw, 3))
            depth_channels = 3 if self.depth_as_rgb else 1
            features[depth_key(cam)] = PolicyFeature(type=FeatureType.VISUAL, shape=(*hw, depth_channels))
            features_map[f"{PIXELS_KEY}/{cam}"] = f"{OBS_IMAGES}.{cam}"
            features_map[depth_key(cam)] = f"{OBS_IMAGES}.{depth_key(cam)}"
        return features, features_map

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of `AlohaRGBDEnv` for this config."""
        return {
            "task": self.task,
            "scene": self.scene,
            "severity": self.severity,
            "cameras": self.cameras,
            "height": self.observation_height,
            "width": self.observation_width,
            "episode_length": self.episode_length,
            "depth_min_m": self.depth_min_m,
            "depth_max_m": self.depth_max_m,
            "shadow_map_size": self.shadow_map_size,
            "multisampling": self.multisampling,
        }

    def create_envs(
        self, n_envs: int, use_async_envs: bool = False
    ) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """Build `{"aloha_rgbd": {0: VectorEnv}}` with `n_envs` copies of the env.

        With `use_async_envs` and `n_envs > 1` each env lives in a forkserver worker; MuJoCo's GL context
        is created there on the first render, never in the parent. Each env freezes once its episode ends
        (LeRobot's `FreezeAfterEpisodeEnd`), so a solved env stops rendering while the batch finishes.
        """
        import gymnasium as gym
        from lerobot.envs.utils import freeze_after_episode_end

        from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv

        if n_envs < 1:
            raise ValueError(f"`n_envs` must be at least 1. Got {n_envs!r}.")
        make_one = freeze_after_episode_end(functools.partial(AlohaRGBDEnv, **self.gym_kwargs))
        env_fns = [make_one for _ in range(n_envs)]
        autoreset = gym.vector.AutoresetMode.SAME_STEP
        if use_async_envs and n_envs > 1:
            vec = gym.vector.AsyncVectorEnv(env_fns, context="forkserver", autoreset_mode=autoreset)
        else:
            vec = gym.vector.SyncVectorEnv(env_fns, autoreset_mode=autoreset)
        return {self.type: {0: vec}}

    def get_env_processors(self) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
        """(pre, post) pipelines: pre moves each depth map to `observation.images.<cam>_depth` (B, 1, H, W)."""
        from lerobot.processor import PolicyProcessorPipeline

        from lerobot_focal.envs.processor_aloha_rgbd import AlohaRGBDDepthToImageStep

        depth_step = AlohaRGBDDepthToImageStep(cameras=list(self.cameras), as_rgb=self.depth_as_rgb)
        pre = PolicyProcessorPipeline(steps=[depth_step])
        return pre, PolicyProcessorPipeline(steps=[])


__all__ = ["CAMERAS", "SCENES", "TASKS", "AlohaRGBDEnvConfig", "depth_key"]
