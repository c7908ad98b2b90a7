"""lerobot-focal: the Focal-CVAE policy and the `aloha_rgbd` RGB-D sim env as a LeRobot plugin.

Importing the package registers `FocalCVAEConfig` (policy type `focal_cvae`), `ACTTrainableNormConfig`
(policy type `act_trainable_norm`: LeRobot's ACT with a trainable trunk norm) and `AlohaRGBDEnvConfig`
(env type `aloha_rgbd`). Both config modules are light: MuJoCo and the model are imported only when an
env or a policy is built.
"""

from lerobot_focal.policy.act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

# Registers the policy's own processor step, so a saved preprocessor loads wherever the plugin is imported.
from lerobot_focal.policy.processor_focal_cvae import ImputeInvalidDepthProcessorStep

try:  # the env plugin lands separately; the policy must not depend on it
    from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig
except ModuleNotFoundError as err:  # pragma: no cover - only while the env module is absent
    if err.name != "lerobot_focal.envs.configuration_aloha_rgbd":
        raise
    AlohaRGBDEnvConfig = None

__all__ = [
    "ACTTrainableNormConfig",
    "AlohaRGBDEnvConfig",
    "FocalCVAEConfig",
    "ImputeInvalidDepthProcessorStep",
]
