"""Env preprocessor of `aloha_rgbd`: depth maps into LeRobot's image keys.

`lerobot.envs.utils.preprocess_observation` only accepts uint8 images in the `pixels` dict, so the env
returns each depth map as a top-level uint16 array `<cam>_depth` (H, W, 1). That function passes it
through as `observation.<cam>_depth`, float (B, H, W, 1) in millimetres; this step renames it to
`observation.images.<cam>_depth` and makes it channel-first (B, 1, H, W), the layout of depth read from a
LeRobotDataset. Values stay in millimetres, 0 = no measurement.
"""

from dataclasses import dataclass, field

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry
from lerobot.utils.constants import OBS_IMAGES, OBS_PREFIX

from lerobot_focal.envs.configuration_aloha_rgbd import depth_key
from lerobot_focal.envs.depth_codec import depth_to_rgb8


@ProcessorStepRegistry.register(name="aloha_rgbd_depth_to_image")
@dataclass
class AlohaRGBDDepthToImageStep(ObservationProcessorStep):
    """Move `observation.<cam>_depth` (B, H, W, 1) to `observation.images.<cam>_depth` (B, 1, H, W)."""

    cameras: list[str] = field(default_factory=lambda: ["top"])
    # Encode depth as a 3-channel image in [0, 1] (`depth_codec.depth_to_rgb8` / 255) for RGB-only policies.
    as_rgb: bool = False

    def observation(self, observation: dict) -> dict:
        for cam in self.cameras:
            source = f"{OBS_PREFIX}{depth_key(cam)}"
            if source not in observation:
                raise KeyError(
                    f"Depth of camera {cam!r} missing: expected key {source!r}. Got keys {sorted(observation)}."
                )
            depth = observation.pop(source)
            if depth.ndim == 3:  # a single, unbatched env
                depth = depth.unsqueeze(0)
            if depth.ndim != 4 or depth.shape[-1] != 1:
                raise ValueError(f"{source!r} must have shape (B, H, W, 1). Got {tuple(depth.shape)}.")
            if self.as_rgb:
                depth = torch.from_numpy(depth_to_rgb8(depth.cpu().numpy())).to(depth.device) / 255.0
            observation[f"{OBS_IMAGES}.{depth_key(cam)}"] = depth.permute(0, 3, 1, 2).to(torch.float32)
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        """Rename the depth features; shapes are already channel-first in LeRobot's policy features."""
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        for cam in self.cameras:
            source = f"{OBS_PREFIX}{depth_key(cam)}"
            if source in obs:
                obs[f"{OBS_IMAGES}.{depth_key(cam)}"] = obs.pop(source)
        return {**features, PipelineFeatureType.OBSERVATION: obs}
