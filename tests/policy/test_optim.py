"""The training preset of focal_cvae and act_trainable_norm: LeRobot's AdamW on torch's fused kernel."""

import torch
from lerobot.optim import AdamWConfig, OptimizerConfig
from lerobot.policies.act.configuration_act import ACTConfig

from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.optim import FusedAdamWConfig


def test_both_policies_train_with_lerobots_adamw_values_on_the_fused_kernel():
    assert OptimizerConfig.get_choice_class("adamw_fused") is FusedAdamWConfig  # a saved run resumes
    focal = FocalCVAEConfig(optimizer_lr=3e-4, optimizer_weight_decay=1e-3).get_optimizer_preset()
    assert isinstance(focal, FusedAdamWConfig) and (focal.lr, focal.weight_decay) == (3e-4, 1e-3)
    act = ACTTrainableNormConfig().get_optimizer_preset()
    assert isinstance(act, FusedAdamWConfig) and vars(act) == vars(ACTConfig().get_optimizer_preset())


def test_the_fused_kernel_takes_the_same_steps_as_lerobots_adamw():
    torch.manual_seed(0)
    model = torch.nn.Sequential(torch.nn.Linear(16, 32), torch.nn.ReLU(), torch.nn.Linear(32, 4))
    twin = torch.nn.Sequential(torch.nn.Linear(16, 32), torch.nn.ReLU(), torch.nn.Linear(32, 4))
    twin.load_state_dict(model.state_dict())
    start = model[0].weight.detach().clone()
    fused = FusedAdamWConfig(lr=1e-2, weight_decay=1e-2).build(model.parameters())
    loop = AdamWConfig(lr=1e-2, weight_decay=1e-2).build(twin.parameters())
    assert fused.defaults["fused"] and not loop.defaults["fused"]
    x = torch.randn(64, 16)
    for _ in range(20):
        for net, opt in ((model, fused), (twin, loop)):
            opt.zero_grad()
            net(x).square().mean().backward()
            opt.step()
    for a, b in zip(model.parameters(), twin.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    assert (model[0].weight - start).abs().max() > 1e-2  # it did train
