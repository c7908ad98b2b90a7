import math

import pytest
import torch

from lerobot_focal.policy.layers.attention import AttentionOutput, DenseAttention, MultiHeadAttention
from lerobot_focal.policy.layers.saliency_attention import (
    SaliencyAttention,
    num_active_queries,
    saliency_measure,
)

B, H, LQ, LK, D = 2, 4, 12, 9, 8


def make_qkv(dtype=torch.float32, seed=0):
    gen = torch.Generator().manual_seed(seed)
    return tuple(torch.randn(B, H, n, D, generator=gen, dtype=dtype) for n in (LQ, LK, LK))


def padding_mask():
    mask = torch.zeros(B, LK, dtype=torch.bool)
    mask[1, -4:] = True  # the second sample has only 5 valid keys
    return mask


def test_num_active_queries():
    assert num_active_queries(1, 5.0) == 1  # ln 1 = 0 -> at least one
    assert num_active_queries(100, 1.0) == 5  # ceil(ln 100) = 5
    assert num_active_queries(100, 5.0) == 25
    assert num_active_queries(10, 5.0) == 10  # capped at L_Q
    with pytest.raises(ValueError, match="saliency_factor"):
        num_active_queries(10, 0.0)
    with pytest.raises(ValueError, match="query_len"):
        num_active_queries(0, 1.0)


def test_saliency_measure_matches_hand_computation():
    q = torch.tensor([[[[1.0, 0.0], [0.0, 2.0]]]])  # (1, 1, 2, 2)
    k = torch.tensor([[[[1.0, 1.0], [3.0, 0.0], [0.0, -1.0]]]])  # (1, 1, 3, 2)
    s = 1 / math.sqrt(2)
    # q0 . k = [1, 3, 0], q1 . k = [2, 0, -2]
    expected = torch.tensor([[[(3 - 4 / 3) * s, (2 - 0) * s]]])
    torch.testing.assert_close(saliency_measure(q, k), expected)
    # Padding the key with the largest score for q0 removes it from max and mean.
    mask = torch.tensor([[False, True, False]])
    expected_masked = torch.tensor([[[(1 - 0.5) * s, (2 - 0) * s]]])
    torch.testing.assert_close(saliency_measure(q, k, key_padding_mask=mask), expected_masked)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("masked", [False, True])
def test_saliency_with_all_queries_active_equals_dense(dtype, masked):
    q, k, v = make_qkv(dtype)
    mask = padding_mask() if masked else None
    saliency = SaliencyAttention(saliency_factor=float(LQ))  # u = L_Q
    dense = DenseAttention()
    res_s = saliency(q, k, v, key_padding_mask=mask, need_weights=True)
    res_d = dense(q, k, v, key_padding_mask=mask)  # the SDPA path
    res_dw = dense(q, k, v, key_padding_mask=mask, need_weights=True)
    assert res_s.active.all()
    torch.testing.assert_close(res_s.out, res_d.out, atol=1e-6, rtol=0)
    torch.testing.assert_close(res_dw.out, res_d.out, atol=1e-6, rtol=0)
    torch.testing.assert_close(res_s.weights, res_dw.weights, atol=1e-6, rtol=0)
    if masked:
        assert (res_s.weights[1, ..., -4:] == 0).all()


def test_inactive_queries_get_mean_of_valid_values_and_always_active_is_kept():
    q, k, v = make_qkv()
    mask = padding_mask()
    attn = SaliencyAttention(saliency_factor=1.0)  # u = ceil(ln 12) = 3
    res = attn(q, k, v, key_padding_mask=mask, always_active=1, need_weights=True)
    assert res.active.sum(-1).eq(3).all()
    assert res.active[..., 0].all()
    valid = (~mask).to(v.dtype)[:, None, :, None]
    mean_v = (v * valid).sum(2) / valid.sum(2)  # (B, H, D)
    inactive = ~res.active
    torch.testing.assert_close(res.out[inactive], mean_v[:, :, None].expand_as(res.out)[inactive])
    # Active rows are ordinary attention rows.
    dense = DenseAttention()(q, k, v, key_padding_mask=mask)
    torch.testing.assert_close(res.out[res.active], dense.out[res.active], atol=1e-6, rtol=0)
    # The selected (non-forced) queries are the most salient ones.
    measure = saliency_measure(q, k, key_padding_mask=mask)
    measure[..., 0] = float("inf")
    expected = torch.zeros_like(res.active).scatter(2, measure.topk(3, dim=-1).indices, True)
    assert torch.equal(res.active, expected)
    # Rows sum to one, inactive rows are uniform over the 5 valid keys of the second sample.
    torch.testing.assert_close(res.weights.sum(-1), torch.ones(B, H, LQ))
    torch.testing.assert_close(
        res.weights[1][inactive[1]], torch.tensor([0.2] * 5 + [0.0] * 4).expand(int(inactive[1].sum()), LK)
    )


def test_more_always_active_than_u_grows_u():
    q, k, v = make_qkv()
    res = SaliencyAttention(saliency_factor=1.0)(q, k, v, always_active=5)
    assert res.active[..., :5].all() and res.active.sum(-1).eq(5).all()


@pytest.mark.parametrize("attn", [DenseAttention(), SaliencyAttention(saliency_factor=1.0)])
@pytest.mark.parametrize("need_weights", [False, True])
def test_fully_masked_rows_are_finite(attn, need_weights):
    q, k, v = make_qkv()
    mask = padding_mask()
    mask[0] = True  # no valid key at all in sample 0
    res = attn(q, k, v, key_padding_mask=mask, need_weights=need_weights)
    assert torch.isfinite(res.out).all()
    assert (res.out[0] == 0).all()
    if need_weights:
        assert torch.isfinite(res.weights).all()
        torch.testing.assert_close(res.weights[1].sum(-1), torch.ones(H, LQ))


def test_saliency_measure_fully_masked_is_finite():
    q, k, _ = make_qkv()
    assert torch.isfinite(saliency_measure(q, k, key_padding_mask=torch.ones(B, LK, dtype=torch.bool))).all()


@pytest.mark.parametrize("attention", [None, SaliencyAttention(saliency_factor=1.0, dropout=0.1)])
def test_multi_head_attention_shapes_determinism_backward(attention):
    torch.manual_seed(0)
    mha = MultiHeadAttention(32, heads=4, attention=attention, dropout=0.1)
    query, key = torch.randn(B, LQ, 32), torch.randn(B, LK, 32, requires_grad=True)
    mask = padding_mask()
    res = mha(query, key, key, key_padding_mask=mask, need_weights=True)
    assert res.out.shape == (B, LQ, 32) and res.weights.shape == (B, 4, LQ, LK)
    torch.testing.assert_close(res.weights.sum(-1), torch.ones(B, 4, LQ))
    mha.eval()
    first = mha(query, key, key, key_padding_mask=mask).out
    assert torch.equal(first, mha(query, key, key, key_padding_mask=mask).out)
    mha.train()
    mha(query, key, key, key_padding_mask=mask).out.square().mean().backward()
    assert key.grad is not None and torch.isfinite(key.grad).all()
    assert all(p.grad is not None for p in mha.parameters())


def test_inner_attention_interface_is_shared():
    q, k, v = make_qkv()
    for attn in (DenseAttention(), SaliencyAttention()):
        res = attn(q, k, v)
        assert isinstance(res, AttentionOutput) and res.out.shape == (B, H, LQ, D) and res.weights is None


def test_bad_inputs_raise():
    q, k, v = make_qkv()
    with pytest.raises(ValueError, match="key_padding_mask"):
        SaliencyAttention()(q, k, v, key_padding_mask=torch.zeros(B, LK + 1, dtype=torch.bool))
    with pytest.raises(TypeError, match="key_padding_mask"):
        DenseAttention()(q, k, v, key_padding_mask=torch.zeros(B, LK))
    with pytest.raises(ValueError, match="always_active"):
        SaliencyAttention()(q, k, v, always_active=LQ + 1)
    with pytest.raises(ValueError, match="disagree"):
        DenseAttention()(q, k[..., :4], v)
    with pytest.raises(ValueError, match="divisible"):
        MultiHeadAttention(30, heads=4)
    with pytest.raises(ValueError, match="dropout"):
        DenseAttention(dropout=1.0)
