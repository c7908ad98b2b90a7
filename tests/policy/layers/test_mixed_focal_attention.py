import pytest
import torch

from lerobot_focal.policy.layers.mixed_focal_attention import FocalSpec, MixedFocalAttention

DIM = 32


def make(**kwargs) -> MixedFocalAttention:
    torch.manual_seed(0)
    return MixedFocalAttention(DIM, focal=FocalSpec(heads=4), dim_feedforward=64, **kwargs)


def maps(batch=2):
    gen = torch.Generator().manual_seed(1)
    return torch.randn(batch, DIM, 15, 20, generator=gen), torch.randn(batch, DIM, 8, 10, generator=gen)


def test_rgbd_shapes_and_backward():
    mfa = make()
    rgb, depth = maps()
    rgb.requires_grad_(True)
    depth.requires_grad_(True)
    rgb_pos, depth_pos = torch.randn(1, 300, DIM), torch.randn(2, 80, DIM)
    tokens = mfa(rgb, depth, rgb_pos=rgb_pos, depth_pos=depth_pos)
    assert tokens.shape == (2, 300 + 80, DIM)
    tokens.square().mean().backward()
    assert rgb.grad.abs().sum() > 0 and depth.grad.abs().sum() > 0
    assert all(p.grad is not None for p in mfa.parameters())


def test_cross_modal_stage_mixes_modalities():
    mfa = make().eval()
    rgb, depth = maps()
    tokens = mfa(rgb, depth)
    changed = mfa(rgb, depth + 1.0)
    # RGB tokens depend on depth through the cross stage.
    assert not torch.allclose(tokens[:, :300], changed[:, :300])
    without_cross = make(use_cross_modal=False).eval()
    t0, t1 = without_cross(rgb, depth), without_cross(rgb, depth + 1.0)
    assert torch.equal(t0[:, :300], t1[:, :300])
    assert without_cross.rgb_cross is None and t0.shape == (2, 380, DIM)


def test_position_embeddings_reach_the_cross_stage():
    mfa = make().eval()
    rgb, depth = maps()
    assert not torch.allclose(mfa(rgb, depth), mfa(rgb, depth, rgb_pos=torch.randn(1, 300, DIM)))


def test_rgb_only():
    mfa = make(use_depth=False)
    rgb, depth = maps()
    assert mfa(rgb, None).shape == (2, 300, DIM)
    assert mfa.depth_self is None
    with pytest.raises(ValueError, match="use_depth=False"):
        mfa(rgb, depth)
    # A depth-capable module also runs RGB-only.
    assert make()(rgb, None).shape == (2, 300, DIM)
    with pytest.raises(ValueError, match="depth_pos"):
        make()(rgb, None, depth_pos=torch.randn(1, 80, DIM))


def test_eval_is_deterministic_and_bad_shapes_raise():
    mfa = make().eval()
    rgb, depth = maps(batch=1)
    assert torch.equal(mfa(rgb, depth), mfa(rgb, depth))
    with pytest.raises(ValueError, match="`depth` must be"):
        mfa(rgb, torch.randn(2, DIM, 8, 10))
    with pytest.raises(ValueError, match="`rgb` must be"):
        mfa(torch.randn(1, DIM + 1, 15, 20), depth)
