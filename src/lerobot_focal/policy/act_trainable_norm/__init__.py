"""LeRobot's ACT with a trainable trunk normalisation (policy type ``act_trainable_norm``).

LeRobot's ACT builds its ResNet with frozen batch norm, which keeps pretrained statistics; trained from
random weights that frozen norm is the identity, so the trunk has no normalisation at all. This variant
changes nothing else: same modules, same weights and initialisation, same processors; only the trunk's
norm layers follow `backbone_norm` (by default the rule focal_cvae's trunks follow), so a comparison
between ACT and focal_cvae compares architectures, not trunk normalisations.
"""

from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig

__all__ = ["ACTTrainableNormConfig"]
