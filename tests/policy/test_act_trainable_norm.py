"""`act_trainable_norm` is LeRobot's ACT but for its trunk's norm layers."""

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy
from torch import nn
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.act_trainable_norm.modeling_act_trainable_norm import ACTTrainableNormPolicy
from tests.policy.tiny import STATE_DIM

SIZES = {"dim_model": 32, "n_heads": 4, "dim_feedforward": 64, "latent_dim": 8, "chunk_size": 6}
SIZES |= {"n_action_steps": 6, "n_encoder_layers": 1, "n_vae_encoder_layers": 1, "device": "cpu"}
NORMS = (nn.BatchNorm2d, nn.GroupNorm, FrozenBatchNorm2d)


def _configure(config):
    config.input_features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        "observation.images.top": PolicyFeature(FeatureType.VISUAL, (3, 64, 96)),
    }
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}
    return config


def _pair(backbone_norm):
    torch.manual_seed(0)
    act = ACTPolicy(_configure(ACTConfig(pretrained_backbone_weights=None, **SIZES)))
    torch.manual_seed(0)  # the same initial weights
    variant = ACTTrainableNormPolicy(
        _configure(
            ACTTrainableNormConfig(pretrained_backbone_weights=None, backbone_norm=backbone_norm, **SIZES)
        )
    )
    return act, variant


def _batch(batch_size=4):
    gen = torch.Generator().manual_seed(1)
    return {
        "observation.state": torch.randn(batch_size, STATE_DIM, generator=gen),
        "observation.images.top": torch.randn(batch_size, 3, 64, 96, generator=gen),
        "action": torch.randn(batch_size, 6, STATE_DIM, generator=gen),
        "action_is_pad": torch.zeros(batch_size, 6, dtype=torch.bool),
    }


def test_with_the_swap_undone_it_is_lerobot_act_output_for_output():
    act, variant = _pair("frozen_batch_norm")
    variant.load_state_dict(act.state_dict())
    batch = _batch()
    for policy in (act, variant):
        policy.eval()
    torch.testing.assert_close(
        variant.predict_action_chunk(batch), act.predict_action_chunk(batch), rtol=0, atol=0
    )
    for policy in (act, variant):
        policy.train()
    torch.manual_seed(2)
    act_loss, _ = act(batch)
    torch.manual_seed(2)
    variant_loss, _ = variant(batch)
    torch.testing.assert_close(variant_loss, act_loss, rtol=0, atol=0)


@pytest.mark.parametrize(("backbone_norm", "layer"), [("auto", nn.BatchNorm2d), ("group_norm", nn.GroupNorm)])
def test_with_the_swap_only_the_trunk_norm_modules_differ(backbone_norm, layer):
    act, variant = _pair(backbone_norm)
    assert variant.config.trunk_norm == ("batch_norm" if backbone_norm == "auto" else backbone_norm)
    act_modules, variant_modules = dict(act.named_modules()), dict(variant.named_modules())
    assert act_modules.keys() == variant_modules.keys()
    # The policy itself is the subclass; below it, only the swapped norms may differ in type.
    swapped = [n for n in act_modules if n and type(act_modules[n]) is not type(variant_modules[n])]
    assert swapped and all(n.startswith("model.backbone.") for n in swapped)
    assert all(
        isinstance(act_modules[n], FrozenBatchNorm2d) and isinstance(variant_modules[n], layer)
        for n in swapped
    )
    assert not any(isinstance(m, FrozenBatchNorm2d) for m in variant.modules())
    # Every other weight is where LeRobot put it, with the same initial values (same seed).
    act_state, variant_state = act.state_dict(), variant.state_dict()
    for key, value in act_state.items():
        if not any(key.startswith(n + ".") for n in swapped):
            torch.testing.assert_close(variant_state[key], value, rtol=0, atol=0)
    # The swapped norms train: their weights get gradients, where the frozen ones have none to get.
    loss, _ = variant(_batch())
    loss.backward()
    norm = variant_modules[swapped[0]]
    assert norm.weight.requires_grad and norm.weight.grad.abs().sum() > 0


def test_pretrained_weights_keep_lerobots_frozen_norm_and_bad_norms_are_refused():
    config = ACTTrainableNormConfig(pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1")
    assert config.trunk_norm == "frozen_batch_norm"
    with pytest.raises(ValueError, match="backbone_norm"):
        ACTTrainableNormConfig(backbone_norm="layer_norm")


def test_lerobot_resolves_the_variant_and_its_processors():
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    assert get_policy_class("act_trainable_norm") is ACTTrainableNormPolicy
    config = _configure(ACTTrainableNormConfig(**SIZES))
    pre, post = make_pre_post_processors(config)
    assert pre is not None and post is not None
