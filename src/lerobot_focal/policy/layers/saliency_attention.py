"""Saliency attention (paper III.C, eq. 3): an :class:`InnerAttention` for :class:`MultiHeadAttention`.

Saliency attention ranks every query by eq. 3,
``M(q_i, K) = max_j(q_i k_j / sqrt(d)) - mean_j(q_i k_j / sqrt(d))``, keeps the top ``u = min(L_Q,
c * ceil(ln L_Q))`` queries per (batch, head) for full softmax attention and gives the others the mean of
V, i.e. a uniform attention distribution. It shares its interface with ``DenseAttention`` (``attention``),
so "saliency with u >= L_Q equals dense attention" is a one-line comparison. Departures from Informer's
ProbSparse, on purpose: the measure is exact (computed from the full score matrix, which the active rows
then reuse) instead of estimated from randomly sampled keys, so the layer is deterministic; key padding is
honoured in the measure, in the softmax and in the mean of V; masking uses ``torch.finfo(dtype).min`` and
rows without any valid key output zeros instead of NaN. Under autocast the scores, the measure, the top-u
choice and the softmax are fp32 (``scaled_scores``); the weighted sums run in V's dtype, and the mean of
V is cast to it before the active rows are merged in (CUDA's autocast computes ``sum`` in fp32).

Axis legend: b - batch, h - heads, i - query positions (L_Q), j - key positions (L_K), d - head dim,
u - number of active queries.
"""

import math

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor

from lerobot_focal.policy.layers.attention import (
    AttentionOutput,
    InnerAttention,
    check_qkv,
    masked_softmax,
    scaled_scores,
    valid_keys,
)


def num_active_queries(query_len: int, saliency_factor: float) -> int:
    """Number of active queries u = min(L_Q, c * ceil(ln L_Q)), at least 1.

    Args:
        query_len: L_Q, the number of queries.
        saliency_factor: c, the paper's sampling factor (Informer's ``factor``).

    Returns:
        u as an int in [1, L_Q].
    """
    if query_len < 1:
        raise ValueError(f"`query_len` must be >= 1. Got {query_len!r}.")
    if saliency_factor <= 0:
        raise ValueError(f"`saliency_factor` must be > 0. Got {saliency_factor!r}.")
    u = int(saliency_factor * math.ceil(math.log(query_len)))
    return max(1, min(query_len, u))


def _saliency_from_scores(scores: Tensor, valid: Tensor) -> Tensor:
    """Eq. 3 from precomputed scaled scores (B, h, i, j) and valid keys (B, j) -> (B, h, i).

    Rows without any valid key get a measure of 0 (they are never meaningfully active).
    """
    valid = valid[:, None, None, :]  # (b, 1, 1, j)
    count = valid.sum(-1).clamp(min=1)  # (b, 1, 1)
    row_max = scores.masked_fill(~valid, torch.finfo(scores.dtype).min).amax(-1)
    row_mean = scores.masked_fill(~valid, 0.0).sum(-1) / count
    return torch.where(valid.any(-1), row_max - row_mean, torch.zeros_like(row_max))


def saliency_measure(q: Tensor, k: Tensor, *, key_padding_mask: Tensor | None = None) -> Tensor:
    """Saliency measure of eq. 3 over the valid keys.

    M(q_i, K) = max_j(q_i k_j^T / sqrt(d)) - mean_j(q_i k_j^T / sqrt(d)), j over non-padded keys.

    Args:
        q: (B, h, L_Q, d) queries.
        k: (B, h, L_K, d) keys.
        key_padding_mask: (B, L_K) bool, True = padded key (excluded from max and mean).

    Returns:
        (B, h, L_Q) saliency of every query; 0 for rows without any valid key.
    """
    check_qkv(q, k, k)
    valid = valid_keys(key_padding_mask, k.shape[0], k.shape[2], k.device)
    return _saliency_from_scores(scaled_scores(q, k), valid)


class SaliencyAttention(InnerAttention):
    """Saliency attention (eq. 3): full attention for the top-u salient queries, mean of V for the rest.

    Deterministic: the measure is exact and the selection is a ``topk`` (no key sampling, no RNG).
    The ``always_active`` leading queries are forced into the active set (e.g. the CLS token); they count
    towards u, and if there are more of them than u, u grows to their number. With ``need_weights`` the inactive
    rows are uniform over the valid keys (that is what "mean of V" means), so every row with a valid key
    sums to 1.
    """

    def __init__(self, *, saliency_factor: float = 5.0, dropout: float = 0.0):
        """Args:
        saliency_factor: c in u = min(L_Q, c * ceil(ln L_Q)).
        dropout: dropout probability on the active queries' attention weights (training only).
        """
        super().__init__(dropout=dropout)
        if saliency_factor <= 0:
            raise ValueError(f"`saliency_factor` must be > 0. Got {saliency_factor!r}.")
        self.saliency_factor = saliency_factor

    def attend(
        self, q: Tensor, k: Tensor, v: Tensor, valid: Tensor | None, always_active: int, need_weights: bool
    ) -> AttentionOutput:
        """Attend the top-u queries fully and give the others the mean of the valid values."""
        b, h, len_q, _ = q.shape
        if valid is None:
            valid = valid_keys(None, k.shape[0], k.shape[2], k.device)
        has_key = valid.any(-1)[:, None, None, None]  # (b, 1, 1, 1)

        # Eq. 3 from the full score matrix (fp32); the active rows reuse these scores below.
        scores = scaled_scores(q, k)
        measure = _saliency_from_scores(scores, valid)  # (b, h, i)
        u = max(num_active_queries(len_q, self.saliency_factor), always_active)
        if always_active:
            forced = torch.arange(len_q, device=measure.device) < always_active  # (i,)
            measure = measure.masked_fill(forced, torch.finfo(measure.dtype).max)
        top = measure.topk(u, dim=-1).indices  # (b, h, u)

        # Full attention for the active queries only.
        top_scores = scores.gather(2, top[..., None].expand(-1, -1, -1, scores.shape[-1]))  # (b, h, u, j)
        top_weights = masked_softmax(top_scores, valid)
        top_out = torch.einsum("bhuj,bhjd->bhud", F.dropout(top_weights, self.dropout_p).to(v.dtype), v)

        # Inactive queries: mean of V over the valid keys (zeros when there is none).
        valid_f = valid[:, None, :, None].to(v.dtype)  # (b, 1, j, 1)
        mean_v = (v * valid_f).sum(2, keepdim=True) / valid_f.sum(2, keepdim=True).clamp(min=1)
        out = (
            mean_v.to(top_out.dtype)
            .expand(b, h, len_q, v.shape[-1])
            .scatter(2, top[..., None].expand(-1, -1, -1, v.shape[-1]), top_out)
        )
        active = torch.zeros(b, h, len_q, dtype=torch.bool, device=q.device).scatter(2, top, True)

        weights = None
        if need_weights:
            uniform = (
                valid[:, None, None, :].to(scores.dtype) / valid.sum(-1).clamp(min=1)[:, None, None, None]
            )
            weights = uniform.expand(b, h, len_q, scores.shape[-1]).scatter(
                2, top[..., None].expand(-1, -1, -1, scores.shape[-1]), top_weights.to(scores.dtype)
            )
        return AttentionOutput(out * has_key, weights, active)
