"""The optimiser of this plugin's policies: LeRobot's AdamW, computed by torch's fused kernel.

`FusedAdamWConfig` (optimizer type ``adamw_fused``) is LeRobot's `AdamWConfig`, every field and default
the same, whose `build` asks torch for its fused AdamW implementation: the same update rule (torch tests
it against the per-parameter loop), done in one kernel over all parameters instead of a dozen small
ops per parameter tensor. On the CPU it runs on whatever torch supports; torch refuses fused on devices
without the kernel, and then the default loop is used. The policy types focal_cvae and
act_trainable_norm take it as their training preset, so the bench's `focal_cvae`, `act_trainable_norm`
and `act_depth_trainable_norm` train with it; LeRobot's `act` keeps its own preset, LeRobot's plain
AdamW, and so do the bench's `act` and `act_depth`.
"""

from dataclasses import asdict, dataclass

import torch
from lerobot.optim import AdamWConfig, OptimizerConfig


@OptimizerConfig.register_subclass("adamw_fused")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """LeRobot's AdamW (same fields, same defaults) built with ``fused=True``."""

    def build(self, params) -> torch.optim.Optimizer:
        kwargs = asdict(self)
        kwargs.pop("grad_clip_norm")
        try:
            return torch.optim.AdamW(params, **kwargs, fused=True)
        except RuntimeError:  # no fused kernel for these parameters' device or dtype
            return torch.optim.AdamW(params, **kwargs)
