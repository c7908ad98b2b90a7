"""Encoder and decoder layers with dense attention equal PyTorch's own transformer layers (post- and pre-norm)."""

import pytest
import torch
from torch import nn

from lerobot_focal.policy.layers.attention import DenseAttention
from lerobot_focal.policy.layers.transformer import DecoderLayer, EncoderLayer, LayerSpec, Residual

B, L, S, D, HEADS, FF = 2, 7, 9, 16, 4, 24


def _copy_attention(ours, theirs: nn.MultiheadAttention) -> None:
    with torch.no_grad():
        for i, proj in enumerate((ours.to_q, ours.to_k, ours.to_v)):
            theirs.in_proj_weight[i * D : (i + 1) * D] = proj.weight
            theirs.in_proj_bias[i * D : (i + 1) * D] = proj.bias
        theirs.out_proj.weight.copy_(ours.to_out.weight)
        theirs.out_proj.bias.copy_(ours.to_out.bias)


def _copy_rest(ours, theirs, residuals: list[Residual]) -> None:
    """The feed-forward, and our residuals' norms into PyTorch's norm1, norm2, ... in that order."""
    with torch.no_grad():
        theirs.linear1.load_state_dict(ours.ff.linear1.state_dict())
        theirs.linear2.load_state_dict(ours.ff.linear2.state_dict())
        for i, res in enumerate(residuals, start=1):
            getattr(theirs, f"norm{i}").load_state_dict(res.norm.state_dict())


def _tokens(*shape: int, seed: int) -> torch.Tensor:
    return torch.randn(*shape, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("pre_norm", [False, True])
def test_encoder_layer_equals_torch_encoder_layer(pre_norm):
    spec = LayerSpec(heads=HEADS, dim_feedforward=FF, dropout=0.0, pre_norm=pre_norm)
    ours = EncoderLayer(D, attention=DenseAttention(), spec=spec).eval()
    theirs = nn.TransformerEncoderLayer(
        D, HEADS, dim_feedforward=FF, dropout=0.0, batch_first=True, norm_first=pre_norm
    ).eval()
    _copy_attention(ours.self_attn, theirs.self_attn)
    _copy_rest(ours, theirs, [ours.attn_residual, ours.ff_residual])
    x = _tokens(B, L, D, seed=0)
    padding = torch.zeros(B, L, dtype=torch.bool)
    padding[1, -2:] = True
    torch.testing.assert_close(
        ours(x, key_padding_mask=padding), theirs(x, src_key_padding_mask=padding), rtol=1e-5, atol=1e-5
    )


@pytest.mark.parametrize("pre_norm", [False, True])
def test_decoder_layer_equals_torch_decoder_layer(pre_norm):
    spec = LayerSpec(heads=HEADS, dim_feedforward=FF, dropout=0.0, pre_norm=pre_norm)
    ours = DecoderLayer(
        D, self_attention=DenseAttention(), cross_attention=DenseAttention(), spec=spec
    ).eval()
    theirs = nn.TransformerDecoderLayer(
        D, HEADS, dim_feedforward=FF, dropout=0.0, batch_first=True, norm_first=pre_norm
    ).eval()
    _copy_attention(ours.self_attn, theirs.self_attn)
    _copy_attention(ours.cross_attn, theirs.multihead_attn)
    _copy_rest(ours, theirs, [ours.self_attn_residual, ours.cross_attn_residual, ours.ff_residual])
    x, memory = _tokens(B, L, D, seed=1), _tokens(B, S, D, seed=2)
    out = ours(x, memory, need_weights=True)
    torch.testing.assert_close(out.out, theirs(x, memory), rtol=1e-5, atol=1e-5)
    assert out.cross_weights.shape == (B, HEADS, L, S) and out.cross_active is None


def test_residual_places_the_norm_before_or_after_the_sum():
    x = _tokens(B, L, D, seed=3)
    pre, post = Residual(D, dropout=0.0, pre_norm=True), Residual(D, dropout=0.0, pre_norm=False)
    with torch.no_grad():  # distinct affine norms, so a swapped placement cannot pass
        for res, seed in ((pre, 4), (post, 5)):
            res.norm.weight.copy_(_tokens(D, seed=seed))
            res.norm.bias.copy_(_tokens(D, seed=seed + 10))
    torch.testing.assert_close(pre(x, torch.tanh), x + torch.tanh(pre.norm(x)))
    torch.testing.assert_close(post(x, torch.tanh), post.norm(x + torch.tanh(x)))
