"""How fast this CPU trains each contender, against the committed reports' machines: the calibration that
lets `--plan` estimate a campaign on a fresh clone (`plan.plan_rates`).

A few training steps of each contender at the preset's sizes, on synthetic inputs of the preset's camera
layout (`cost.train_step_times`, in the preset's precision), give seconds per step here. Their ratio to
the seconds per step of the same contender's training stages in a committed report is this CPU's speed
factor for that contender; the plan scales the report's rates by it. Synthetic steps leave out data
loading, so the factor compares compute, not input pipelines.
"""

import logging

from lerobot.configs import FeatureType, PolicyFeature

from lerobot_focal.bench.contenders import Contender
from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.bench.run.cost import train_step_times

logger = logging.getLogger(__name__)

STATE_DIM = 14
# Training steps timed per contender (after one warm-up): a few seconds each at the cpu preset's sizes.
CALIBRATION_STEPS = 3


def _features(contender: Contender, preset: BenchPreset) -> dict[str, PolicyFeature]:
    """The input features of the dataset view the contender trains on, one top camera."""
    hw = (preset.height, preset.width)
    features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        "observation.images.top": PolicyFeature(FeatureType.VISUAL, (3, *hw)),
    }
    if contender.view == "rgbd":
        features["observation.images.top_depth"] = PolicyFeature(FeatureType.VISUAL, (1, *hw))
        features["observation.velocity"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    elif contender.view == "depth_rgb":
        features["observation.images.top_depth"] = PolicyFeature(FeatureType.VISUAL, (3, *hw))
    return features


def build_policy(contender: Contender, preset: BenchPreset):
    """The contender's policy as the preset trains it (its `policy_fields`), on the CPU, random weights."""
    fields = {**contender.policy_fields(preset), "device": "cpu", "use_amp": False}
    if contender.policy_type == "focal_cvae":
        from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig as Config
        from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy as Policy
    elif contender.policy_type == "act_trainable_norm":
        from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import (
            ACTTrainableNormConfig as Config,
        )
        from lerobot_focal.policy.act_trainable_norm.modeling_act_trainable_norm import (
            ACTTrainableNormPolicy as Policy,
        )
    else:
        from lerobot.policies.act.configuration_act import ACTConfig as Config
        from lerobot.policies.act.modeling_act import ACTPolicy as Policy

        fields.pop("backbone_norm", None)
    config = Config(**fields)
    config.input_features = _features(contender, preset)
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}
    return Policy(config)


def seconds_per_step(contender: Contender, preset: BenchPreset, steps: int = CALIBRATION_STEPS) -> float:
    """Median seconds of one training step of `contender` here, at the preset's batch and precision."""
    import torch

    threads = torch.get_num_threads()
    policy = build_policy(contender, preset)
    variant = "bf16+fused" if preset.use_amp else "fp32+fused"
    seconds = train_step_times(policy, preset.batch_size, dtypes=(variant,), repeats=steps)[variant]
    logger.info(
        "calibration: %s trains at %.3f s per step here (%s, batch %d, %d torch threads)",
        contender.name,
        seconds,
        variant,
        preset.batch_size,
        threads,
    )
    return seconds
