"""Pre/post-processing pipelines of the Focal-CVAE policy, built from LeRobot's processor steps.

Pre-processing: Rename -> Batch (+ velocity) -> Device -> ImputeInvalidDepth -> Normalize (dataset stats, mean/std for
RGB, depth, state, velocity and action). Post-processing: Unnormalize -> Device(cpu).

`ImputeInvalidDepthProcessorStep` exists because depth sensors (and our
renderer) mark "no measurement" with 0 and sometimes give non-finite values: normalising those as if
they were distances would feed the network the largest-magnitude inputs of the image and NaN into the
loss. Imputing the dataset's mean depth makes them exactly 0 after normalisation - a neutral value.
"""

from dataclasses import dataclass, field
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_focal.policy.configuration_focal_cvae import OBS_VELOCITY, FocalCVAEConfig


@ProcessorStepRegistry.register(name="focal_cvae_impute_invalid_depth")
@dataclass
class ImputeInvalidDepthProcessorStep(ObservationProcessorStep):
    """Replace invalid depth pixels (<= `min_valid_depth` or non-finite) by a per-stream fill value.

    Attributes:
        fill_values: depth key -> value in the stream's unit (the dataset mean, so that the normaliser
            maps invalid pixels to 0).
        min_valid_depth: readings at or below this are "no measurement". Sensors write 0; LeRobot's
            depth-video quantiser then stores 0 as its `depth_min` (0.01 m), so 10 mm is the default.
    """

    fill_values: dict[str, float] = field(default_factory=dict)
    min_valid_depth: float = 10.0

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key, fill in self.fill_values.items():
            depth = observation.get(key)
            if depth is None:
                continue
            valid = torch.isfinite(depth) & (depth > self.min_valid_depth)
            observation[key] = torch.where(valid, depth, torch.full_like(depth, fill))
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"fill_values": dict(self.fill_values), "min_valid_depth": self.min_valid_depth}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name="focal_cvae_velocity_batch_dim")
@dataclass
class AddVelocityBatchDimProcessorStep(ObservationProcessorStep):
    """Give a single-frame `observation.velocity` (D,) its batch axis, as LeRobot's batch step does for
    `observation.state` (it knows only the state, env-state and image keys)."""

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        velocity = observation.get(OBS_VELOCITY)
        if isinstance(velocity, torch.Tensor) and velocity.dim() == 1:
            observation[OBS_VELOCITY] = velocity.unsqueeze(0)
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def _depth_fill_values(
    config: FocalCVAEConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None
) -> dict[str, float]:
    fill_values = {}
    for key in config.depth_features:
        mean = (dataset_stats or {}).get(key, {}).get("mean")
        fill_values[key] = float(torch.as_tensor(mean).float().mean()) if mean is not None else 0.0
    return fill_values


def make_focal_cvae_pre_post_processors(
    config: FocalCVAEConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the policy's pre- and post-processor from LeRobot's default steps plus depth imputation.

    Args:
        config: the policy config (its features and normalisation mapping).
        dataset_stats: LeRobot dataset statistics, keyed by feature.

    Returns:
        (preprocessor, postprocessor) pipelines with LeRobot's standard names, so they save and load
        with the checkpoint and travel to the Hub with it.
    """
    steps = make_default_policy_processor_steps(config, dataset_stats, normalizer_device=config.device)
    impute_depth = ImputeInvalidDepthProcessorStep(
        fill_values=_depth_fill_values(config, dataset_stats), min_valid_depth=config.depth_min_valid
    )
    return make_policy_processor_pipelines(
        input_steps=[
            steps.rename_observations,
            steps.add_batch_dim,
            AddVelocityBatchDimProcessorStep(),
            steps.to_device,
            impute_depth,
            steps.normalize,
        ],
        output_steps=[steps.unnormalize, steps.to_cpu],
    )
