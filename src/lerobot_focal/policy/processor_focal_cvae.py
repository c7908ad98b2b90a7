"""Pre/post-processing pipelines of the Focal-CVAE policy, built from LeRobot's processor steps.

Pre-processing: Rename -> ConvertInputDtypes -> Batch (+ velocity) -> CheckInputs -> Device ->
ImputeInvalidDepth -> Normalize (dataset stats, mean/std for RGB, depth, state, velocity and action). Post-processing:
Unnormalize -> Device(cpu). With `depth_normalization="valid"` the normaliser leaves depth in mm and holes
become 0: the network standardises depth over its valid pixels and marks the holes (`ValidDepthNorm`).

`ConvertInputDtypesProcessorStep` is the one place where input dtypes are interpreted (uint8 RGB is
0-255, float RGB is [0, 1], integer or float depth is in the dataset's unit; numpy arrays become
tensors), so a RealSense uint16 frame, a float16 frame or a numpy array from a user's control loop all
reach the network as the float32 values the dataset loader gives in training.

`ImputeInvalidDepthProcessorStep` exists because depth sensors (and our
renderer) mark "no measurement" with 0 and sometimes give non-finite values: normalising those as if
they were distances would feed the network the largest-magnitude inputs of the image and NaN into the
loss. Imputing the dataset's mean depth makes them exactly 0 after normalisation - a neutral value; with
`depth_normalization="valid"` they are written as 0 mm, the "no reading" the network's validity mask reads.
"""

import copy
import logging
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_focal.constants import MIN_VALID_DEPTH_MM, OBS_VELOCITY
from lerobot_focal.policy.configuration_focal_cvae import DEPTH_UNITS, FocalCVAEConfig
from lerobot_focal.policy.input_checks import check_inputs

logger = logging.getLogger(__name__)


def _as_real_tensor(key: str, value: Any) -> tuple[torch.Tensor, str]:
    """`value` (tensor, numpy array or nested numbers) as a float32 tensor, and the kind of its dtype:
    "uint8", "int" (any other integer dtype) or "float".

    Integer values convert exactly up to 2**24 and to the nearest float32 beyond; float64 values beyond
    the float32 range become +-inf. Raises TypeError for bool, complex and non-numeric inputs.
    """
    if isinstance(value, torch.Tensor):
        if value.dtype == torch.bool or value.is_complex():
            raise TypeError(f"`{key}` must hold real numbers (an integer or float dtype). Got {value.dtype}.")
        kind = "float" if value.is_floating_point() else "uint8" if value.dtype == torch.uint8 else "int"
        return value.to(torch.float32), kind
    array = np.asarray(value)
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.number) or np.iscomplexobj(array):
        raise TypeError(
            f"`{key}` must be a torch.Tensor or numpy array of real numbers (an integer or float dtype). "
            f"Got {type(value).__name__} of dtype {array.dtype}."
        )
    with np.errstate(over="ignore", invalid="ignore"):  # float64 beyond float32 -> inf, documented
        converted = array.astype(np.float32)  # a new C-contiguous array, even from a negative-stride view
    kind = (
        "float" if np.issubdtype(array.dtype, np.floating) else "uint8" if array.dtype == np.uint8 else "int"
    )
    return torch.from_numpy(converted), kind


class _ValueStep(ObservationProcessorStep):
    """An observation step that changes values only: features pass unchanged; its config is its fields."""

    def get_config(self) -> dict[str, Any]:
        return {f.name: copy.copy(getattr(self, f.name)) for f in fields(self)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name="focal_cvae_input_dtypes")
@dataclass
class ConvertInputDtypesProcessorStep(_ValueStep):
    """Convert every policy input, torch tensor or numpy array of any real dtype, to a float32 tensor.

    The one place where dtypes are interpreted, before batching, imputation and normalisation:

    - RGB (`rgb_keys`, channel-first (C, H, W) or (B, C, H, W)):
        - uint8 is 0-255 and becomes x / 255 (what LeRobot's env processor and dataset loader hand over
          already as float).
        - float16 / bfloat16 / float32 / float64 is taken to be in [0, 1] already and is not rescaled.
          Values up to `rgb_range_slack` outside [0, 1] (resampling overshoot) are clamped to [0, 1];
          anything further out (0-255 floats, frames that are already normalised) or non-finite raises
          ValueError naming the key and its range.
        - any other dtype (uint16, int64, bool, ...) raises TypeError: its scale is ambiguous.
    - Depth (`depth_keys`, (1, H, W) or (B, 1, H, W)): any integer dtype (uint16 mm from RealSense and
      the `aloha_rgbd` env, int32, ...) or float dtype becomes float32 with the same values, i.e. it is read
      in the unit the training dataset records (mm for LeRobot depth recordings); no unit conversion
      happens here. Holes (0), non-finite values and float64 values beyond the float32 range (which
      become inf) pass through for `ImputeInvalidDepthProcessorStep` to impute. bool raises TypeError.
    - Everything else listed in `other_keys` (state, velocity): any integer or float dtype becomes
      float32 with the same values.

    Tensors keep their device (the device step comes next); numpy arrays, negative-stride views
    included, become CPU tensors. Keys absent from the observation are skipped. Layouts are not changed: a channel-last frame is
    refused with a clear error by the policy's shape check, never transposed by guess.
    """

    rgb_keys: list[str] = field(default_factory=list)
    depth_keys: list[str] = field(default_factory=list)
    other_keys: list[str] = field(default_factory=list)
    rgb_range_slack: float = 0.5

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key in self.rgb_keys:
            if key in observation:
                observation[key] = self._rgb(key, observation[key])
        for key in (*self.depth_keys, *self.other_keys):
            if key in observation:
                observation[key] = _as_real_tensor(key, observation[key])[0]
        return observation

    def _rgb(self, key: str, value: Any) -> torch.Tensor:
        raw_dtype = getattr(value, "dtype", type(value).__name__)
        rgb, kind = _as_real_tensor(key, value)
        if kind == "uint8":
            return rgb / 255.0
        if kind != "float":
            raise TypeError(
                f"`{key}` (RGB) must be uint8 (0-255) or a float dtype in [0, 1]. Got {raw_dtype}: its "
                "scale is ambiguous; convert it to uint8 or to float in [0, 1] first."
            )
        if rgb.numel() == 0:
            return rgb
        low, high = torch.stack([rgb.amin(), rgb.amax()]).tolist()  # NaN propagates; one device sync
        if not (math.isfinite(low) and math.isfinite(high)):
            bad = int((~torch.isfinite(rgb)).sum())
            raise ValueError(
                f"`{key}` (RGB) has {bad} non-finite value(s) (NaN/inf); colour frames must be finite. "
                "(Invalid depth is imputed; invalid colour is not guessed.)"
            )
        slack = self.rgb_range_slack
        if low < -slack or high > 1.0 + slack:
            raise ValueError(
                f"`{key}` (RGB, {raw_dtype}) must be in [0, 1] for a float dtype. Got values in "
                f"[{low:.4g}, {high:.4g}]: for 0-255 frames pass uint8 or divide by 255; frames must not be "
                "normalised already (the preprocessor normalises)."
            )
        return rgb if low >= 0.0 and high <= 1.0 else rgb.clamp(0.0, 1.0)  # no copy when in range


@ProcessorStepRegistry.register(name="focal_cvae_impute_invalid_depth")
@dataclass
class ImputeInvalidDepthProcessorStep(_ValueStep):
    """Replace invalid depth pixels (<= `min_valid_depth`, > `max_valid_depth` or non-finite) by a
    per-stream fill value.

    Attributes:
        fill_values: depth key -> value in the stream's unit: the dataset mean, so that the normaliser
            maps invalid pixels to 0, or 0 with `depth_normalization="valid"` (depth stays in mm, and 0
            is the "no reading" that the network masks).
        min_valid_depth: readings at or below this are "no measurement". Sensors write 0; LeRobot's
            depth-video quantiser then stores 0 as its `depth_min` (0.01 m), so 10 mm is the default.
        max_valid_depth: readings above this are no measurement either (float overflow, error codes):
            normalised, they would be large enough to overflow the depth trunk's activations to inf.
    """

    fill_values: dict[str, float] = field(default_factory=dict)
    min_valid_depth: float = MIN_VALID_DEPTH_MM
    max_valid_depth: float = 1e6

    def __post_init__(self):
        self._warned: set[str] = set()  # streams already warned about (`_warn_once`)
        self._logged: set[str] = set()  # streams whose valid share was logged (their first frames)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key, fill in self.fill_values.items():
            depth = observation.get(key)
            if depth is None:
                continue
            valid = torch.isfinite(depth) & (depth > self.min_valid_depth) & (depth <= self.max_valid_depth)
            if key not in self._logged or key not in self._warned:
                # One reduction (and one device sync) serves the log line and the warning.
                share = float(valid.float().mean()) if depth.numel() else 1.0
                if key not in self._logged:
                    self._logged.add(key)
                    logger.info(
                        "focal_cvae: `%s`: %.1f%% of the first frames' pixels are valid depth (the rest are "
                        "holes, imputed with %.0f mm).",
                        key,
                        100 * share,
                        fill,
                    )
                if key not in self._warned:
                    self._warn_once(key, depth, share)
            observation[key] = torch.where(valid, depth, torch.full_like(depth, fill))
        return observation

    def _warn_once(self, key: str, depth: torch.Tensor, share: float) -> None:
        """Warn, once per stream, when its frames are (almost) all holes: because the depth looks like
        metres (most readings in (0, min_valid], the hole band of mm), or because the camera sees
        nothing; either way the policy would see no depth. `share`: the frame's valid fraction."""
        if depth.numel() == 0 or share >= MIN_VALID_SHARE:
            return
        self._warned.add(key)
        small = float(((depth > 0) & (depth <= self.min_valid_depth)).float().mean())
        if small > 0.5:
            logger.warning(
                "focal_cvae: `%s`: %.0f%% of a frame reads between 0 and %g, the band of 'no "
                "measurement' in mm, so all of it would be imputed as holes: this looks like depth in "
                "metres. Train (or load) the policy with --policy.depth_unit=m, which converts metres to mm.",
                key,
                100 * small,
                self.min_valid_depth,
            )
        else:
            logger.warning(
                "focal_cvae: `%s`: %.1f%% of a frame is a valid depth reading (the rest is holes: 0, "
                "<= %g mm, > %g mm or non-finite); the policy sees almost no depth. Check the depth camera.",
                key,
                100 * share,
                self.min_valid_depth,
                self.max_valid_depth,
            )


@ProcessorStepRegistry.register(name="focal_cvae_depth_to_mm")
@dataclass
class DepthToMillimetresProcessorStep(_ValueStep):
    """Multiply each depth stream by `scale` (1000 for metres), so that every later step reads mm."""

    depth_keys: list[str] = field(default_factory=list)
    scale: float = 1000.0

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key in self.depth_keys:
            if key in observation:
                observation[key] = observation[key] * self.scale
        return observation


@ProcessorStepRegistry.register(name="focal_cvae_velocity_batch_dim")
@dataclass
class AddVelocityBatchDimProcessorStep(_ValueStep):
    """Give a single-frame `observation.velocity` (D,) its batch axis, as LeRobot's batch step does for
    `observation.state` (it knows only the state, env-state and image keys)."""

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        velocity = observation.get(OBS_VELOCITY)
        if isinstance(velocity, torch.Tensor) and velocity.dim() == 1:
            observation[OBS_VELOCITY] = velocity.unsqueeze(0)
        return observation


@ProcessorStepRegistry.register(name="focal_cvae_check_inputs")
@dataclass
class CheckInputsProcessorStep(_ValueStep):
    """Refuse, with the key, the expected and given shapes and the fix, any input that does not have its
    trained shape, before the normaliser would fail on it with a bare broadcasting error
    (`input_checks.check_inputs`).

    Attributes:
        shapes: input key -> its trained shape ((C, H, W) or (D,)).
        depth_keys: the depth maps among them.
    """

    shapes: dict[str, list[int]] = field(default_factory=dict)
    depth_keys: list[str] = field(default_factory=list)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        expected = {key: tuple(shape) for key, shape in self.shapes.items()}
        check_inputs(observation, expected, tuple(self.depth_keys), require_all=False)
        return observation


# Below this share of valid pixels in a stream's first frame, the preprocessor warns (depth in metres, or
# a camera that sees nothing).
MIN_VALID_SHARE = 0.05
# Statistics LeRobot computes per feature that scale with the value (counts do not).
_SCALED_STATS = ("mean", "std", "min", "max", "q01", "q10", "q50", "q90", "q99")


def _scaled_stats(name: str, value: Any, scale: float) -> Any:
    """A statistic of a depth stream in mm (`scale` x the dataset's unit); counts stay as they are."""
    if name not in _SCALED_STATS:
        return value
    return value * scale if isinstance(value, torch.Tensor | np.ndarray) else np.asarray(value) * scale


def _log_depth_statistics(config: FocalCVAEConfig, dataset_stats: dict | None) -> None:
    """One line per depth stream at training start: the statistics normalisation uses, in mm. Refuses
    statistics whose largest reading is a hole (at most `depth_min_valid` mm): every pixel would be
    imputed and the policy blind, the signature of depth in metres read as mm."""
    for key in config.depth_features:
        stats = (dataset_stats or {}).get(key, {})
        if "max" in stats and float(torch.as_tensor(stats["max"]).float().max()) <= config.depth_min_valid:
            largest = float(torch.as_tensor(stats["max"]).float().max())
            raise ValueError(
                f"`{key}`: the dataset's largest depth reading is {largest:g} in the unit "
                f"`depth_unit={config.depth_unit!r}` assumes, at or below the {config.depth_min_valid:g} mm "
                "under which depth counts as 'no measurement': every pixel would be a hole and the policy "
                "blind. Depth in metres needs --policy.depth_unit=m; a camera that recorded nothing needs "
                "another recording (or --policy.use_depth=false)."
            )
        if config.depth_normalization == "valid":
            logger.info(
                "focal_cvae: `%s` standardised by the network over its valid pixels; holes (<= %g mm) set "
                "to 0 and marked by a validity channel.",
                key,
                config.depth_min_valid,
            )
        elif "mean" in stats and "std" in stats:
            mean = float(torch.as_tensor(stats["mean"]).float().mean())
            std = float(torch.as_tensor(stats["std"]).float().mean())
            logger.info(
                "focal_cvae: `%s` normalised with the dataset's mean %.0f mm and std %.0f mm (holes "
                "included); holes (<= %g mm) are imputed with the mean.",
                key,
                mean,
                std,
                config.depth_min_valid,
            )


def _depth_fill_values(
    config: FocalCVAEConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None
) -> dict[str, float]:
    """Per depth stream the value holes are written as: the dataset mean ("dataset"), or 0 ("valid")."""
    if config.depth_normalization == "valid":
        return dict.fromkeys(config.depth_features, 0.0)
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
    """Build the policy's pre- and post-processor from LeRobot's default steps plus dtype conversion
    and depth imputation.

    Args:
        config: the policy config (its features and normalisation mapping).
        dataset_stats: LeRobot dataset statistics, keyed by feature.

    Returns:
        (preprocessor, postprocessor) pipelines with LeRobot's standard names, so they save and load
        with the checkpoint and travel to the Hub with it.
    """
    scale = DEPTH_UNITS[config.depth_unit]
    if scale != 1.0 and dataset_stats is not None:  # the statistics follow the depth into mm
        dataset_stats = {
            key: (
                {name: _scaled_stats(name, value, scale) for name, value in stats.items()}
                if key in config.depth_features
                else stats
            )
            for key, stats in dataset_stats.items()
        }
    _log_depth_statistics(config, dataset_stats)
    steps = make_default_policy_processor_steps(config, dataset_stats, normalizer_device=config.device)
    if config.depth_normalization == "valid":
        # The dataset statistics count holes as distances; the network standardises depth itself. The
        # keys the normaliser reads are saved with it, so depth stays out even when LeRobot, fine-tuning
        # a checkpoint, overwrites the normaliser's statistics with the dataset's.
        steps.normalize.normalize_observation_keys = {
            key for key in config.input_features if key not in config.depth_features
        }
    convert_dtypes = ConvertInputDtypesProcessorStep(
        rgb_keys=list(config.rgb_features),
        depth_keys=list(config.depth_features),
        other_keys=[k for k in config.input_features if k not in config.image_features],
    )
    impute_depth = ImputeInvalidDepthProcessorStep(
        fill_values=_depth_fill_values(config, dataset_stats),
        min_valid_depth=config.depth_min_valid,
        max_valid_depth=config.depth_max_valid,
    )
    return make_policy_processor_pipelines(
        input_steps=[
            steps.rename_observations,
            convert_dtypes,
            *([DepthToMillimetresProcessorStep(list(config.depth_features), scale)] if scale != 1.0 else []),
            steps.add_batch_dim,
            AddVelocityBatchDimProcessorStep(),
            CheckInputsProcessorStep(
                shapes={k: list(ft.shape) for k, ft in config.input_features.items()},
                depth_keys=list(config.depth_features),
            ),
            steps.to_device,
            impute_depth,
            steps.normalize,
        ],
        output_steps=[steps.unnormalize, steps.to_cpu],
    )
