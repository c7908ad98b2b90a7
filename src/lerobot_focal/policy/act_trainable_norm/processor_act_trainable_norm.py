"""Processors of `act_trainable_norm`: LeRobot ACT's, unchanged (the variant differs only in its trunk)."""

from lerobot.policies.act.processor_act import make_act_pre_post_processors

from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig


def make_act_trainable_norm_pre_post_processors(config: ACTTrainableNormConfig, dataset_stats=None):
    """LeRobot's ACT pre- and post-processing pipelines for this config."""
    return make_act_pre_post_processors(config, dataset_stats=dataset_stats)
