"""Saliency attention (paper III.C, eq. 3) and the multi-head wrapper it plugs into.

Following Informer's ``AttentionLayer`` design, the projections live in :class:`MultiHeadAttention` and the
inner attention is injected: :class:`DenseAttention` and :class:`SaliencyAttention` share one forward
interface, so "saliency with u >= L_Q equals dense attention" is a one-line comparison.

Saliency attention ranks every query by eq. 3,
``M(q_i, K) = max_j(q_i k_j / sqrt(d)) - mean_j(q_i k_j / sqrt(d))``, keeps the top ``u = min(L_Q,
c * ceil(ln L_Q))`` queries per (batch, head) for full softmax attention and gives the others the mean of
V, i.e. a uniform attention distribution. Departures from Informer's ProbSparse, on purpose: the measure
is exact (computed from the full score matrix, which the active rows then reuse) instead of estimated
from randomly sampled keys, so the layer is deterministic; key padding is honoured in the measure, in the
softmax and in the mean of V; masking uses ``torch.finfo(dtype).min`` and rows without any valid key
output zeros instead of NaN.

Axis legend: b - batch, h - heads, i - query positions (L_Q), j - key positions (L_K), d - head dim,
u - number of active queries.
"""

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F  # noqa: N812
from einops import rearrange
from torch import Tensor, nn


class AttentionOutput(NamedTuple):
    """Result of an inner attention.

    Attributes:
        out: (B, h, L_Q, d) attended values.
        weights: (B, h, L_Q, L_K) attention distribution (before dropout) or None unless asked for.
        active: (B, h, L_Q) bool, True for queries that got full attention; None for dense attention.
    """

    out: Tensor
    weights: Tensor | None
    active: Tensor | None


class MultiHeadAttentionOutput(NamedTuple):
    """Result of :class:`MultiHeadAttention`.

    Attributes:
        out: (B, L_Q, D) output tokens.
        weights: (B, h, L_Q, L_K) attention distribution per head, or None unless asked for.
        active: (B, h, L_Q) bool, the queries saliency attention attended fully; None for dense.
    """

    out: Tensor
    weights: Tensor | None
    active: Tensor | None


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


def _valid_keys(key_padding_mask: Tensor | None, batch: int, key_len: int, device: torch.device) -> Tensor:
    """(B, L_K) bool, True for keys that may be attended (the inverse of the padding mask)."""
    if key_padding_mask is None:
        return torch.ones(batch, key_len, dtype=torch.bool, device=device)
    if key_padding_mask.dtype != torch.bool:
        raise TypeError(
            f"`key_padding_mask` must be a bool tensor (True = padded). Got {key_padding_mask.dtype}."
        )
    if key_padding_mask.shape != (batch, key_len):
        raise ValueError(
            f"`key_padding_mask` must have shape (B, L_K) = {(batch, key_len)}. "
            f"Got {tuple(key_padding_mask.shape)}."
        )
    return ~key_padding_mask


def _check_qkv(q: Tensor, k: Tensor, v: Tensor) -> None:
    if q.dim() != 4 or k.dim() != 4 or v.dim() != 4:
        raise ValueError(
            f"q, k and v must be (B, h, L, d). Got {tuple(q.shape)}, {tuple(k.shape)} and {tuple(v.shape)}."
        )
    if k.shape[:3] != v.shape[:3] or q.shape[:2] != k.shape[:2] or q.shape[-1] != k.shape[-1]:
        raise ValueError(
            "q (B, h, L_Q, d), k (B, h, L_K, d) and v (B, h, L_K, d_v) disagree: "
            f"got {tuple(q.shape)}, {tuple(k.shape)} and {tuple(v.shape)}."
        )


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
    _check_qkv(q, k, k)
    valid = _valid_keys(key_padding_mask, k.shape[0], k.shape[2], k.device)
    scores = torch.einsum("bhid,bhjd->bhij", q, k) / math.sqrt(q.shape[-1])
    return _saliency_from_scores(scores, valid)


def _masked_softmax(scores: Tensor, valid: Tensor) -> Tensor:
    """Softmax over keys with padded keys excluded; rows without valid keys become all zeros.

    Args:
        scores: (B, h, i, j) scaled scores.
        valid: (B, j) bool.
    """
    valid = valid[:, None, None, :]
    weights = scores.masked_fill(~valid, torch.finfo(scores.dtype).min).softmax(-1)
    # With every key masked the softmax is uniform over padding: zero it instead of attending to padding.
    return weights * valid.any(-1, keepdim=True)


class DenseAttention(nn.Module):
    """Standard scaled dot-product attention with key padding (the ``use_saliency=False`` path).

    Uses ``F.scaled_dot_product_attention`` unless the weights are asked for.
    """

    def __init__(self, *, dropout: float = 0.0):
        """Args:
        dropout: dropout probability on the attention weights (training only).
        """
        super().__init__()
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"`dropout` must be in [0, 1). Got {dropout!r}.")
        self.dropout = dropout

    def forward(
        self,
        q: Tensor,
        k: Tensor,
        v: Tensor,
        *,
        key_padding_mask: Tensor | None = None,
        always_active: Tensor | None = None,
        need_weights: bool = False,
    ) -> AttentionOutput:
        """Attend every query to every valid key.

        Args:
            q: (B, h, L_Q, d); k: (B, h, L_K, d); v: (B, h, L_K, d_v).
            key_padding_mask: (B, L_K) bool, True = padded key.
            always_active: (L_Q,) bool; accepted for interface parity (every query is active here).
            need_weights: also return the (B, h, L_Q, L_K) attention weights.

        Returns:
            AttentionOutput(out (B, h, L_Q, d_v), weights or None, active=None).
        """
        _check_qkv(q, k, v)
        valid = _valid_keys(key_padding_mask, k.shape[0], k.shape[2], k.device)
        if always_active is not None and always_active.shape != (q.shape[2],):
            raise ValueError(
                f"`always_active` must have shape (L_Q,) = ({q.shape[2]},). Got {tuple(always_active.shape)}."
            )
        has_key = valid.any(-1)[:, None, None, None]  # (b, 1, 1, 1)
        p = self.dropout if self.training else 0.0
        if not need_weights:
            # Rows with no valid key would be NaN in SDPA: let them see all keys, then zero them.
            attn_mask = (valid | ~has_key[:, 0, 0])[:, None, None, :]
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=attn_mask, dropout_p=p)
            return AttentionOutput(out * has_key, None, None)
        scores = torch.einsum("bhid,bhjd->bhij", q, k) / math.sqrt(q.shape[-1])
        weights = _masked_softmax(scores, valid)
        out = torch.einsum("bhij,bhjd->bhid", F.dropout(weights, p), v)
        return AttentionOutput(out, weights, None)


class SaliencyAttention(nn.Module):
    """Saliency attention (eq. 3): full attention for the top-u salient queries, mean of V for the rest.

    Deterministic: the measure is exact and the selection is a ``topk`` (no key sampling, no RNG).
    """

    def __init__(self, *, saliency_factor: float = 5.0, dropout: float = 0.0):
        """Args:
        saliency_factor: c in u = min(L_Q, c * ceil(ln L_Q)).
        dropout: dropout probability on the active queries' attention weights (training only).
        """
        super().__init__()
        if saliency_factor <= 0:
            raise ValueError(f"`saliency_factor` must be > 0. Got {saliency_factor!r}.")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"`dropout` must be in [0, 1). Got {dropout!r}.")
        self.saliency_factor = saliency_factor
        self.dropout = dropout

    def forward(
        self,
        q: Tensor,
        k: Tensor,
        v: Tensor,
        *,
        key_padding_mask: Tensor | None = None,
        always_active: Tensor | None = None,
        need_weights: bool = False,
    ) -> AttentionOutput:
        """Attend the top-u queries fully and give the others the mean of the valid values.

        Args:
            q: (B, h, L_Q, d); k: (B, h, L_K, d); v: (B, h, L_K, d_v).
            key_padding_mask: (B, L_K) bool, True = padded key.
            always_active: (L_Q,) bool, queries forced into the active set (e.g. the CLS token). They
                count towards u; if there are more of them than u, u grows to their number.
            need_weights: also return the (B, h, L_Q, L_K) weights; inactive rows are uniform over the
                valid keys (that is what "mean of V" means), so every row with a valid key sums to 1.

        Returns:
            AttentionOutput(out (B, h, L_Q, d_v), weights or None, active (B, h, L_Q) bool).
        """
        _check_qkv(q, k, v)
        b, h, len_q, _ = q.shape
        valid = _valid_keys(key_padding_mask, b, k.shape[2], k.device)
        has_key = valid.any(-1)[:, None, None, None]  # (b, 1, 1, 1)

        # Eq. 3 from the full score matrix; the active rows reuse these scores below.
        scores = torch.einsum("bhid,bhjd->bhij", q, k) / math.sqrt(q.shape[-1])
        measure = _saliency_from_scores(scores, valid)  # (b, h, i)
        u = num_active_queries(len_q, self.saliency_factor)
        if always_active is not None:
            if always_active.dtype != torch.bool or always_active.shape != (len_q,):
                raise ValueError(
                    f"`always_active` must be a bool tensor of shape (L_Q,) = ({len_q},). "
                    f"Got {always_active.dtype} {tuple(always_active.shape)}."
                )
            u = max(u, int(always_active.sum()))
            measure = measure.masked_fill(always_active.to(measure.device), torch.finfo(measure.dtype).max)
        top = measure.topk(u, dim=-1).indices  # (b, h, u)

        # Full attention for the active queries only.
        top_scores = scores.gather(2, top[..., None].expand(-1, -1, -1, scores.shape[-1]))  # (b, h, u, j)
        top_weights = _masked_softmax(top_scores, valid)
        p = self.dropout if self.training else 0.0
        top_out = torch.einsum("bhuj,bhjd->bhud", F.dropout(top_weights, p), v)

        # Inactive queries: mean of V over the valid keys (zeros when there is none).
        valid_f = valid[:, None, :, None].to(v.dtype)  # (b, 1, j, 1)
        mean_v = (v * valid_f).sum(2, keepdim=True) / valid_f.sum(2, keepdim=True).clamp(min=1)
        out = mean_v.expand(b, h, len_q, v.shape[-1]).scatter(
            2, top[..., None].expand(-1, -1, -1, v.shape[-1]), top_out
        )
        active = torch.zeros(b, h, len_q, dtype=torch.bool, device=q.device).scatter(2, top, True)

        weights = None
        if need_weights:
            uniform = (
                valid[:, None, None, :].to(scores.dtype) / valid.sum(-1).clamp(min=1)[:, None, None, None]
            )
            weights = uniform.expand(b, h, len_q, scores.shape[-1]).scatter(
                2, top[..., None].expand(-1, -1, -1, scores.shape[-1]), top_weights
            )
        return AttentionOutput(out * has_key, weights, active)


class MultiHeadAttention(nn.Module):
    """Multi-head attention: q/k/v/out projections around an injected inner attention.

    Axis legend: b - batch, i - query tokens, j - key tokens, h - heads, d - head dim, D = h * d.
    """

    def __init__(self, dim: int, *, heads: int = 8, attention: nn.Module | None = None, dropout: float = 0.0):
        """Args:
        dim: D, the token width (must be divisible by ``heads``).
        heads: h, the number of heads.
        attention: the inner attention (:class:`DenseAttention` or :class:`SaliencyAttention`);
            ``None`` builds ``DenseAttention()``.
        dropout: dropout probability on the output projection (the inner attention has its own dropout
            on the attention weights).
        """
        super().__init__()
        if dim % heads != 0:
            raise ValueError(f"`dim` must be divisible by `heads`. Got dim={dim!r}, heads={heads!r}.")
        self.heads = heads
        self.to_q = nn.Linear(dim, dim)
        self.to_k = nn.Linear(dim, dim)
        self.to_v = nn.Linear(dim, dim)
        self.to_out = nn.Linear(dim, dim)
        self.attention = attention if attention is not None else DenseAttention()
        self.out_dropout = nn.Dropout(dropout)

    def forward(
        self,
        query: Tensor,
        key: Tensor,
        value: Tensor,
        *,
        key_padding_mask: Tensor | None = None,
        always_active: Tensor | None = None,
        need_weights: bool = False,
    ) -> MultiHeadAttentionOutput:
        """Project, attend per head, merge the heads and project back.

        Args:
            query: (B, L_Q, D); key: (B, L_K, D); value: (B, L_K, D).
            key_padding_mask: (B, L_K) bool, True = padded key.
            always_active: (L_Q,) bool, queries the saliency attention must keep active.
            need_weights: also return the (B, h, L_Q, L_K) attention weights.

        Returns:
            MultiHeadAttentionOutput(out (B, L_Q, D), weights (B, h, L_Q, L_K) or None, active or None).
        """
        q, k, v = (
            rearrange(proj(t), "b n (h d) -> b h n d", h=self.heads)
            for proj, t in ((self.to_q, query), (self.to_k, key), (self.to_v, value))
        )
        res = self.attention(
            q, k, v, key_padding_mask=key_padding_mask, always_active=always_active, need_weights=need_weights
        )
        out = self.out_dropout(self.to_out(rearrange(res.out, "b h n d -> b n (h d)")))
        return MultiHeadAttentionOutput(out, res.weights, res.active)
