"""The Focal-CVAE policy (LeRobot policy type ``focal_cvae``), exported as LeRobot's bring-your-own-policy
guide lays a policy package out: the config, the policy and the processor factory.

The config is imported at once (LeRobot registers it while it parses the command line); the policy and
the processor factory on first access, so that importing the plugin loads no model code, and no library
(such as `datasets`) that reads its settings from the environment at import, before our CLIs set them.
"""

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

_LAZY = {
    "FocalCVAEPolicy": "lerobot_focal.policy.modeling_focal_cvae",
    "make_focal_cvae_pre_post_processors": "lerobot_focal.policy.processor_focal_cvae",
}

__all__ = ["FocalCVAEConfig", "FocalCVAEPolicy", "make_focal_cvae_pre_post_processors"]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
