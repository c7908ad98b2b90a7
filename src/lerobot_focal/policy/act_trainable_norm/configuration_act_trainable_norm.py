"""Configuration of `ACTTrainableNormPolicy`: LeRobot's `ACTConfig` plus the trunk's norm."""

import logging
from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.policies.act.configuration_act import ACTConfig

from lerobot_focal.cpu_features import emulated_bf16_warning
from lerobot_focal.policy.configuration_focal_cvae import BACKBONE_NORMS, resolve_trunk_norm

logger = logging.getLogger(__name__)


@PreTrainedConfig.register_subclass("act_trainable_norm")
@dataclass
class ACTTrainableNormConfig(ACTConfig):
    """LeRobot's ACT configuration, every field and default unchanged, plus `backbone_norm`; its training
    preset is ACT's AdamW on torch's fused kernel (`FusedAdamWConfig`), as focal_cvae's.

    `backbone_norm`, one of BACKBONE_NORMS: "auto" (default) is frozen batch norm with pretrained weights,
    which is LeRobot's ACT exactly, and trainable batch norm without them, as focal_cvae's trunks;
    "frozen_batch_norm" is LeRobot's ACT whatever the weights; "batch_norm" and "group_norm" force those.
    """

    # The ResNet trunk's normalisation layers (see the class docstring).
    backbone_norm: str = "auto"

    def __post_init__(self):
        super().__post_init__()
        if self.backbone_norm not in BACKBONE_NORMS:
            raise ValueError(
                f"`backbone_norm` must be one of {list(BACKBONE_NORMS)}. Got {self.backbone_norm!r}."
            )
        if (warning := emulated_bf16_warning(self.device, self.use_amp)) is not None:
            logger.warning(warning)

    def get_optimizer_preset(self) -> AdamWConfig:
        """ACT's AdamW preset (same learning rate and weight decay) on torch's fused kernel, as focal_cvae's."""
        from lerobot_focal.policy.optim import FusedAdamWConfig

        return FusedAdamWConfig(**vars(super().get_optimizer_preset()))

    @property
    def trunk_norm(self) -> str:
        """`backbone_norm` with "auto" resolved against `pretrained_backbone_weights`."""
        return resolve_trunk_norm(self.backbone_norm, self.pretrained_backbone_weights)
