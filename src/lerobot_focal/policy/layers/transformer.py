"""Transformer encoder and decoder layers whose attention is injected (dense or saliency).

The layers follow ACT's (DETR's) layout - positions added to queries and keys, never to values; post-norm by
default - so that with dense attention the Focal-CVAE's "baseline" ablation is ACT. Which inner attention
runs (`DenseAttention` or `SaliencyAttention`) is decided by the caller, so one layer class serves both
ablation arms.

Axes: b - batch, l - query tokens, s - key/value tokens, d - model width, h - heads.
"""

from typing import NamedTuple

from lerobot.policies.act.modeling_act import get_activation_fn
from torch import Tensor, nn

from lerobot_focal.policy.layers.saliency_attention import MultiHeadAttention


def _with_pos(x: Tensor, pos: Tensor | None) -> Tensor:
    return x if pos is None else x + pos


class FeedForward(nn.Module):
    """Linear -> activation -> dropout -> Linear, (b, l, d) -> (b, l, d)."""

    def __init__(self, dim: int, *, hidden_dim: int, activation: str = "relu", dropout: float = 0.1):
        super().__init__()
        self.linear1 = nn.Linear(dim, hidden_dim)
        self.linear2 = nn.Linear(hidden_dim, dim)
        self.dropout = nn.Dropout(dropout)
        self.activation = get_activation_fn(activation)

    def forward(self, x: Tensor) -> Tensor:
        return self.linear2(self.dropout(self.activation(self.linear1(x))))


class EncoderLayer(nn.Module):
    """Self-attention + feed-forward with residuals (post-norm unless `pre_norm`)."""

    def __init__(
        self,
        dim: int,
        *,
        attention: nn.Module,
        heads: int = 8,
        dim_feedforward: int = 3200,
        activation: str = "relu",
        dropout: float = 0.1,
        pre_norm: bool = False,
    ):
        super().__init__()
        self.self_attn = MultiHeadAttention(dim, heads=heads, attention=attention)
        self.ff = FeedForward(dim, hidden_dim=dim_feedforward, activation=activation, dropout=dropout)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(
        self,
        x: Tensor,
        *,
        pos: Tensor | None = None,
        key_padding_mask: Tensor | None = None,
        always_active: Tensor | None = None,
    ) -> Tensor:
        """x: (b, l, d); pos: (b or 1, l, d); key_padding_mask: (b, l) True = padded -> (b, l, d)."""
        skip = x
        if self.pre_norm:
            x = self.norm1(x)
        qk = _with_pos(x, pos)
        x = self.self_attn(qk, qk, x, key_padding_mask=key_padding_mask, always_active=always_active).out
        x = skip + self.dropout1(x)
        if self.pre_norm:
            skip = x
            x = self.norm2(x)
        else:
            x = self.norm1(x)
            skip = x
        x = skip + self.dropout2(self.ff(x))
        if not self.pre_norm:
            x = self.norm2(x)
        return x


class Encoder(nn.Module):
    """A stack of `EncoderLayer`s (final LayerNorm with pre-norm, as in ACT)."""

    def __init__(self, layers: list[EncoderLayer], *, dim: int, pre_norm: bool = False):
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = nn.LayerNorm(dim) if pre_norm else nn.Identity()

    def forward(
        self,
        x: Tensor,
        *,
        pos: Tensor | None = None,
        key_padding_mask: Tensor | None = None,
        always_active: Tensor | None = None,
    ) -> Tensor:
        for layer in self.layers:
            x = layer(x, pos=pos, key_padding_mask=key_padding_mask, always_active=always_active)
        return self.norm(x)


class DecoderLayerOutput(NamedTuple):
    out: Tensor  # (b, l, d)
    cross_weights: Tensor | None  # (b, h, l, s) cross-attention weights, when asked for
    cross_active: Tensor | None  # (b, h, l) queries saliency attention attended fully; None if dense


class DecoderLayer(nn.Module):
    """Self-attention over the action queries, cross-attention to the memory, feed-forward."""

    def __init__(
        self,
        dim: int,
        *,
        self_attention: nn.Module,
        cross_attention: nn.Module,
        heads: int = 8,
        dim_feedforward: int = 3200,
        activation: str = "relu",
        dropout: float = 0.1,
        pre_norm: bool = False,
    ):
        super().__init__()
        self.self_attn = MultiHeadAttention(dim, heads=heads, attention=self_attention)
        self.cross_attn = MultiHeadAttention(dim, heads=heads, attention=cross_attention)
        self.ff = FeedForward(dim, hidden_dim=dim_feedforward, activation=activation, dropout=dropout)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.norm3 = nn.LayerNorm(dim)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)
        self.dropout3 = nn.Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(
        self,
        x: Tensor,
        memory: Tensor,
        *,
        query_pos: Tensor | None = None,
        memory_pos: Tensor | None = None,
        need_weights: bool = False,
    ) -> DecoderLayerOutput:
        """x: (b, l, d) queries; memory: (b, s, d); positions broadcastable to them."""
        skip = x
        if self.pre_norm:
            x = self.norm1(x)
        qk = _with_pos(x, query_pos)
        x = skip + self.dropout1(self.self_attn(qk, qk, x).out)
        if self.pre_norm:
            skip = x
            x = self.norm2(x)
        else:
            x = self.norm1(x)
            skip = x
        cross = self.cross_attn(
            _with_pos(x, query_pos), _with_pos(memory, memory_pos), memory, need_weights=need_weights
        )
        x = skip + self.dropout2(cross.out)
        if self.pre_norm:
            skip = x
            x = self.norm3(x)
        else:
            x = self.norm2(x)
            skip = x
        x = skip + self.dropout3(self.ff(x))
        if not self.pre_norm:
            x = self.norm3(x)
        return DecoderLayerOutput(out=x, cross_weights=cross.weights, cross_active=cross.active)
