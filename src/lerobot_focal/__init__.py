"""lerobot-focal: the Focal-CVAE policy and the `aloha_rgbd` RGB-D sim env as a LeRobot plugin.

Importing the package registers `FocalCVAEConfig` (policy type `focal_cvae`), `ACTTrainableNormConfig`
(policy type `act_trainable_norm`: LeRobot's ACT with a trainable trunk norm), `FusedAdamWConfig`
(optimizer type `adamw_fused`: their training preset) and `AlohaRGBDEnvConfig` (env type `aloha_rgbd`). The env config module is light: MuJoCo is imported only when an
env is built.
"""

from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig
from lerobot_focal.policy.act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

# Registers the `adamw_fused` optimizer type, so that a saved train_config.json resumes.
from lerobot_focal.policy.optim import FusedAdamWConfig

# Registers the policy's own processor step, so a saved preprocessor loads wherever the plugin is imported.
from lerobot_focal.policy.processor_focal_cvae import ImputeInvalidDepthProcessorStep

__all__ = [
    "ACTTrainableNormConfig",
    "AlohaRGBDEnvConfig",
    "FocalCVAEConfig",
    "FusedAdamWConfig",
    "ImputeInvalidDepthProcessorStep",
]
