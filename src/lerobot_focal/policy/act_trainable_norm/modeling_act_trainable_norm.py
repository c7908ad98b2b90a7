"""`ACTTrainableNormPolicy`: LeRobot's `ACTPolicy` whose ResNet trunk has the configured norm layers.

::

    LeRobot ACTPolicy(config)            built as LeRobot builds it (frozen batch norm in the trunk)
      model.backbone: every FrozenBatchNorm2d(C) -> trunk_norm_layer(config.trunk_norm)(C)
                      (batch norm takes over the frozen one's weight, bias and running statistics)

Nothing else changes: the transformer, the CVAE, the loss, `select_action` and the processors are
LeRobot's. With `trunk_norm == "frozen_batch_norm"` no module is swapped and the policy is ACT.
"""

import torch
from lerobot.policies.act.modeling_act import ACTPolicy
from torch import nn
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.layers.backbones import trunk_norm_layer


class ACTTrainableNormPolicy(ACTPolicy):
    """LeRobot's ACT with `config.trunk_norm` norm layers in its ResNet trunk (type ``act_trainable_norm``)."""

    config_class = ACTTrainableNormConfig
    name = "act_trainable_norm"

    def __init__(self, config: ACTTrainableNormConfig, **kwargs):
        super().__init__(config, **kwargs)
        if config.trunk_norm != "frozen_batch_norm" and hasattr(self.model, "backbone"):
            swap_frozen_batch_norm(self.model.backbone, config.trunk_norm)


def swap_frozen_batch_norm(module: nn.Module, norm: str) -> None:
    """Replace every FrozenBatchNorm2d under `module`, in place, by a `norm` layer of the same width.

    A batch norm starts from the frozen layer's affine weights and running statistics, so in evaluation
    it computes what the frozen layer did until training moves it; a group norm keeps the affine weights.
    """
    for name, child in module.named_children():
        if isinstance(child, FrozenBatchNorm2d):
            channels = child.weight.shape[0]
            new = trunk_norm_layer(norm)(channels)
            with torch.no_grad():
                new.weight.copy_(child.weight)
                new.bias.copy_(child.bias)
                if isinstance(new, nn.BatchNorm2d):
                    new.running_mean.copy_(child.running_mean)
                    new.running_var.copy_(child.running_var)
            setattr(module, name, new)
        else:
            swap_frozen_batch_norm(child, norm)
