"""Multi-head attention with an injected inner attention, and the dense inner attention.

Following Informer's ``AttentionLayer`` design, the projections live in :class:`MultiHeadAttention` and the
inner attention is injected. Every inner attention is an :class:`InnerAttention`: one forward interface
and one set of input checks, so :class:`DenseAttention` and ``SaliencyAttention`` (in
``saliency_attention``) are interchangeable and "saliency with u >= L_Q equals dense attention" is a
one-line comparison. Key padding is honoured everywhere; masking uses ``torch.finfo(dtype).min`` and rows
without any valid key output zeros instead of NaN.

Mixed precision: the scores q k^T / sqrt(d) are computed from a pre-scaled q (no overflow of the fp16
matmul) and returned in fp32, so the softmax and the saliency measure run in fp32 under autocast; the
weighted sum of V runs in V's dtype.

Axis legend: b - batch, h - heads, i - query positions (L_Q), j - key positions (L_K), d - head dim,
D = h * d the token width.
"""

import math
from abc import abstractmethod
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


def valid_keys(key_padding_mask: Tensor | None, batch: int, key_len: int, device: torch.device) -> Tensor:
    """(B, L_K) bool, True for keys that may be attended (the inverse of the padding mask)."""
    if key_padding_mask is None:
        return torch.ones(batch, key_len, dtype=torch.bool, device=device)
    check_key_padding_mask(key_padding_mask, batch, key_len)
    return ~key_padding_mask


def check_key_padding_mask(key_padding_mask: Tensor, batch: int, key_len: int) -> None:
    """Raise unless `key_padding_mask` is a (B, L_K) bool tensor (True = padded)."""
    if key_padding_mask.dtype != torch.bool:
        raise TypeError(
            f"`key_padding_mask` must be a bool tensor (True = padded). Got {key_padding_mask.dtype}."
        )
    if key_padding_mask.shape != (batch, key_len):
        raise ValueError(
            f"`key_padding_mask` must have shape (B, L_K) = {(batch, key_len)}. "
            f"Got {tuple(key_padding_mask.shape)}."
        )


def check_qkv(q: Tensor, k: Tensor, v: Tensor) -> None:
    """Raise ValueError unless q (B, h, L_Q, d), k (B, h, L_K, d) and v (B, h, L_K, d_v) agree."""
    if q.dim() != 4 or k.dim() != 4 or v.dim() != 4:
        raise ValueError(
            f"q, k and v must be (B, h, L, d). Got {tuple(q.shape)}, {tuple(k.shape)} and {tuple(v.shape)}."
        )
    if k.shape[:3] != v.shape[:3] or q.shape[:2] != k.shape[:2] or q.shape[-1] != k.shape[-1]:
        raise ValueError(
            "q (B, h, L_Q, d), k (B, h, L_K, d) and v (B, h, L_K, d_v) disagree: "
            f"got {tuple(q.shape)}, {tuple(k.shape)} and {tuple(v.shape)}."
        )


def scaled_scores(q: Tensor, k: Tensor) -> Tensor:
    """q k^T / sqrt(d): (B, h, i, d) x (B, h, j, d) -> (B, h, i, j), in fp32.

    q is scaled before the matmul, so a half-precision matmul (autocast) cannot overflow where the
    unscaled product would; the result is upcast so that softmax and saliency measure run in fp32.
    """
    return torch.einsum("bhid,bhjd->bhij", q * (1.0 / math.sqrt(q.shape[-1])), k).float()


def masked_softmax(scores: Tensor, valid: Tensor) -> Tensor:
    """Softmax over keys with padded keys excluded; rows without valid keys become all zeros.

    Args:
        scores: (B, h, i, j) scaled scores.
        valid: (B, j) bool.
    """
    valid = valid[:, None, None, :]
    weights = scores.masked_fill(~valid, torch.finfo(scores.dtype).min).softmax(-1)
    # With every key masked the softmax is uniform over padding: zero it instead of attending to padding.
    return weights * valid.any(-1, keepdim=True)


class InnerAttention(nn.Module):
    """The interface :class:`MultiHeadAttention` injects: per-head q, k, v in, :class:`AttentionOutput` out.

    `forward` checks the inputs and resolves the key padding; subclasses implement `attend`.
    """

    def __init__(self, *, dropout: float = 0.0):
        """Args:
        dropout: dropout probability on the attention weights (training only).
        """
        super().__init__()
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"`dropout` must be in [0, 1). Got {dropout!r}.")
        self.dropout = dropout

    @property
    def dropout_p(self) -> float:
        """The dropout probability in effect: `dropout` in training, 0 in eval."""
        return self.dropout if self.training else 0.0

    def forward(
        self,
        q: Tensor,
        k: Tensor,
        v: Tensor,
        *,
        key_padding_mask: Tensor | None = None,
        always_active: int = 0,
        need_weights: bool = False,
    ) -> AttentionOutput:
        """Attend the queries to the valid keys.

        Args:
            q: (B, h, L_Q, d); k: (B, h, L_K, d); v: (B, h, L_K, d_v).
            key_padding_mask: (B, L_K) bool, True = padded key.
            always_active: the number of leading queries that must get full attention (e.g. the CLS
                token); every query does in dense attention, which accepts it for interface parity. A
                Python int, so that choosing the active set needs no device-to-host copy.
            need_weights: also return the (B, h, L_Q, L_K) attention weights.

        Returns:
            AttentionOutput(out (B, h, L_Q, d_v), weights or None, active (B, h, L_Q) or None).
        """
        check_qkv(q, k, v)
        valid = None
        if key_padding_mask is not None:
            check_key_padding_mask(key_padding_mask, k.shape[0], k.shape[2])
            valid = ~key_padding_mask
        if not isinstance(always_active, int) or not 0 <= always_active <= q.shape[2]:
            raise ValueError(
                f"`always_active` must be an int in [0, L_Q = {q.shape[2]}] (the leading queries that always "
                f"get full attention). Got {always_active!r}."
            )
        return self.attend(q, k, v, valid=valid, always_active=always_active, need_weights=need_weights)

    @abstractmethod
    def attend(
        self, q: Tensor, k: Tensor, v: Tensor, valid: Tensor | None, always_active: int, need_weights: bool
    ) -> AttentionOutput:
        """The attention itself on checked inputs; `valid` (B, L_K) bool marks the keys that may be
        attended, None when every key may (no padding mask: the fast path without any mask).

        Each subclass (dense, saliency) implements it; the base class only checks the inputs.
        """


class DenseAttention(InnerAttention):
    """Standard scaled dot-product attention with key padding (the ``use_saliency=False`` path).

    Uses ``F.scaled_dot_product_attention`` unless the weights are asked for, with no mask at all when
    nothing is padded (a boolean mask rules out the fused kernels).
    """

    def attend(
        self, q: Tensor, k: Tensor, v: Tensor, valid: Tensor | None, always_active: int, need_weights: bool
    ) -> AttentionOutput:
        """Every query attends to every valid key; `always_active` changes nothing here."""
        if not need_weights:
            if valid is None:
                return AttentionOutput(
                    F.scaled_dot_product_attention(q, k, v, dropout_p=self.dropout_p), None, None
                )
            has_key = valid.any(-1)[:, None, None, None]  # (b, 1, 1, 1)
            # Rows with no valid key would be NaN in SDPA: let them see all keys, then zero them.
            attn_mask = (valid | ~has_key[:, 0, 0])[:, None, None, :]
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=attn_mask, dropout_p=self.dropout_p)
            return AttentionOutput(out * has_key, None, None)
        if valid is None:
            valid = valid_keys(None, k.shape[0], k.shape[2], k.device)
        weights = masked_softmax(scaled_scores(q, k), valid)
        out = torch.einsum("bhij,bhjd->bhid", F.dropout(weights, self.dropout_p).to(v.dtype), v)
        return AttentionOutput(out, weights, None)


class MultiHeadAttention(nn.Module):
    """Multi-head attention: q/k/v/out projections around an injected inner attention.

    Axis legend: b - batch, i - query tokens, j - key tokens, h - heads, d - head dim, D = h * d.
    """

    def __init__(
        self, dim: int, *, heads: int = 8, attention: InnerAttention | None = None, dropout: float = 0.0
    ):
        """Args:
        dim: D, the token width (must be divisible by ``heads``).
        heads: h, the number of heads.
        attention: the inner attention (:class:`DenseAttention` or ``SaliencyAttention``);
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
        **attention_inputs: Tensor | bool | None,
    ) -> MultiHeadAttentionOutput:
        """Project, attend per head, merge the heads and project back.

        Args:
            query: (B, L_Q, D); key: (B, L_K, D); value: (B, L_K, D).
            attention_inputs: key_padding_mask, always_active and need_weights, passed unchanged to the
                inner attention, as `InnerAttention.forward` documents them (weights: (B, h, L_Q, L_K)).

        Returns:
            MultiHeadAttentionOutput(out (B, L_Q, D), weights (B, h, L_Q, L_K) or None, active or None).
        """
        q, k, v = (
            rearrange(proj(t), "b n (h d) -> b h n d", h=self.heads)
            for proj, t in ((self.to_q, query), (self.to_k, key), (self.to_v, value))
        )
        res = self.attention(q, k, v, **attention_inputs)
        out = self.out_dropout(self.to_out(rearrange(res.out, "b h n d -> b n (h d)")))
        return MultiHeadAttentionOutput(out, res.weights, res.active)
