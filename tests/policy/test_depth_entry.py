"""Depth that enters closed (`depth_gate`) and the modality embedding (`modality_embedding`)."""

import pytest
import torch

from lerobot_focal.policy.layers.gate import TanhGate
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import make_batch, make_config


def _actions(policy, batch):
    with torch.no_grad():
        return policy.model(batch).actions


@pytest.mark.parametrize("use_mfa", [True, False])
def test_a_closed_gate_makes_the_initial_policy_blind_to_depth(use_mfa):
    torch.manual_seed(0)
    policy = FocalCVAEPolicy(make_config(depth_gate=True, use_mfa=use_mfa)).eval()
    batch = make_batch(policy.config)
    other = dict(
        batch, **{"observation.images.top_depth": torch.randn_like(batch["observation.images.top_depth"])}
    )
    torch.testing.assert_close(_actions(policy, batch), _actions(policy, other), rtol=0, atol=0)
    # The same model with depth fused at full strength does see the change.
    torch.manual_seed(0)
    open_policy = FocalCVAEPolicy(make_config(depth_gate=False, use_mfa=use_mfa)).eval()
    assert not torch.allclose(_actions(open_policy, batch), _actions(open_policy, other))


def test_a_closed_gate_still_gets_a_gradient_and_opens():
    torch.manual_seed(0)
    policy = FocalCVAEPolicy(make_config(depth_gate=True)).train()
    gates = {n: m for n, m in policy.named_modules() if isinstance(m, TanhGate)}
    # The memory's gate and the RGB <- depth cross-attention's gate; the depth <- RGB stage is not gated.
    assert sorted(gates) == ["model.vision.depth_gate", "model.vision.mfa.rgb_cross.gate"]
    assert all(g.openness == 0.0 for g in gates.values())
    loss, _ = policy(make_batch(policy.config))
    loss.backward()
    for name, gate in gates.items():
        assert gate.alpha.grad is not None and gate.alpha.grad.abs() > 0, name
    # Closed, the gated depth trunk gets no gradient at all: depth cannot move the loss yet.
    depth_grads = [
        p.grad for n, p in policy.named_parameters() if n.startswith("model.vision.depth_backbone")
    ]
    assert all(g is None or g.abs().sum() == 0 for g in depth_grads)
    torch.optim.SGD(policy.parameters(), lr=1.0).step()
    assert all(g.openness != 0.0 for g in gates.values())


def test_the_gate_is_absent_without_depth():
    policy = FocalCVAEPolicy(make_config(depth=False, depth_gate=True))
    assert not any(isinstance(m, TanhGate) for m in policy.modules())


def test_the_modality_embedding_tells_rgb_from_depth_tokens():
    torch.manual_seed(0)
    policy = FocalCVAEPolicy(make_config(modality_embedding=True)).eval()
    embed = policy.model.modality_embed
    assert embed.shape == (2, policy.config.dim_model)
    assert 0 < embed.std() < 0.1  # small against the unit-scale sine positions
    batch = make_batch(policy.config)
    before = _actions(policy, batch)
    with torch.no_grad():
        embed[1] += 1.0  # move the depth tokens' positions only
    assert not torch.allclose(before, _actions(policy, batch))
    with torch.no_grad():
        embed[1] -= 1.0
        embed[0] += 1.0  # now the RGB tokens' positions only
    assert not torch.allclose(before, _actions(policy, batch))
    loss, _ = policy.train()(make_batch(policy.config))
    loss.backward()
    assert embed.grad is not None and (embed.grad.abs().sum(-1) > 0).all()


def test_without_the_switches_no_new_parameter():
    names = {n for n, _ in FocalCVAEPolicy(make_config()).named_parameters()}
    assert not any("gate" in n or "modality_embed" in n for n in names)
