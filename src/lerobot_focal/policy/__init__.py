"""The Focal-CVAE policy (LeRobot policy type ``focal_cvae``), laid out as LeRobot's own policies and as its
bring-your-own-policy guide exports them: the config, the policy and the processor factory."""

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors

__all__ = ["FocalCVAEConfig", "FocalCVAEPolicy", "make_focal_cvae_pre_post_processors"]
