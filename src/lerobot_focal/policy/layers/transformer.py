"""Transformer encoder and decoder layers whose attention is injected (dense or saliency).

The layers follow ACT's (DETR's) layout - positions added to queries and keys, never to values; post-norm by
default - so that with dense attention the Focal-CVAE's "baseline" ablation has ACT's transformer (where the
whole network still differs from LeRobot's ACT: `FocalCVAEConfig`'s docstring lists how). Which inner attention
runs (`DenseAttention` or `SaliencyAttention`) is decided by the caller, so one layer class serves both
ablation arms.

Axes: b - batch, l - query tokens, s - key/value tokens, d - model width, h - heads.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from lerobot.policies.act.modeling_act import get_activation_fn
from torch import Tensor, nn

from lerobot_focal.policy.layers.attention import InnerAttention, MultiHeadAttention, MultiHeadAttentionOutput


def _with_pos(x: Tensor, pos: Tensor | None) -> Tensor:
    return x if pos is None else x + pos


class Residual(nn.Module):
    """One residual sublayer around f: ``x + dropout(f(norm(x)))`` pre-norm, ``norm(x + dropout(f(x)))``
    post-norm (ACT's `pre_norm`; post-norm by default). Holds the sublayer's LayerNorm and dropout."""

    def __init__(self, dim: int, *, dropout: float = 0.1, pre_norm: bool = False):
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(self, x: Tensor, sublayer: Callable[[Tensor], Tensor]) -> Tensor:
        """x: (b, l, d); sublayer: f, (b, l, d) -> (b, l, d) (an attention or the feed-forward)."""
        if self.pre_norm:
            return x + self.dropout(sublayer(self.norm(x)))
        return self.norm(x + self.dropout(sublayer(x)))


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


@dataclass(frozen=True)
class LayerSpec:
    """Settings shared by the encoder and decoder layers (ACT's names and defaults).

    Attributes:
        heads: h, attention heads.
        dim_feedforward: hidden width of the feed-forward network.
        activation: its activation (ACT's `get_activation_fn`: "relu", "gelu" or "glu").
        dropout: dropout on every residual branch and inside the feed-forward network.
        pre_norm: LayerNorm before each sublayer; False = after the residual sum (ACT's default).
    """

    heads: int = 8
    dim_feedforward: int = 3200
    activation: str = "relu"
    dropout: float = 0.1
    pre_norm: bool = False

    def feed_forward(self, dim: int) -> FeedForward:
        return FeedForward(
            dim, hidden_dim=self.dim_feedforward, activation=self.activation, dropout=self.dropout
        )

    def residual(self, dim: int) -> Residual:
        return Residual(dim, dropout=self.dropout, pre_norm=self.pre_norm)


class EncoderLayer(nn.Module):
    """Self-attention + feed-forward with residuals (post-norm unless `spec.pre_norm`)."""

    def __init__(self, dim: int, *, attention: InnerAttention, spec: LayerSpec | None = None):
        """Args:
        dim: d, the token width.
        attention: the inner attention of the self-attention (dense or saliency).
        spec: heads, feed-forward, dropout and norm placement; None = defaults.
        """
        super().__init__()
        spec = spec or LayerSpec()
        self.self_attn = MultiHeadAttention(dim, heads=spec.heads, attention=attention)
        self.ff = spec.feed_forward(dim)
        self.attn_residual = spec.residual(dim)
        self.ff_residual = spec.residual(dim)

    def forward(
        self,
        x: Tensor,
        *,
        pos: Tensor | None = None,
        key_padding_mask: Tensor | None = None,
        always_active: int = 0,
    ) -> Tensor:
        """x: (b, l, d); pos: (b or 1, l, d); key_padding_mask: (b, l) True = padded -> (b, l, d)."""

        def attend(y: Tensor) -> Tensor:
            qk = _with_pos(y, pos)
            return self.self_attn(
                qk, qk, y, key_padding_mask=key_padding_mask, always_active=always_active
            ).out

        return self.ff_residual(self.attn_residual(x, attend), self.ff)


class Encoder(nn.Module):
    """A stack of `EncoderLayer`s (final LayerNorm with pre-norm, as in ACT)."""

    def __init__(self, layers: list[EncoderLayer], *, dim: int, pre_norm: bool = False):
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = nn.LayerNorm(dim) if pre_norm else nn.Identity()

    def forward(self, x: Tensor, **layer_inputs: Tensor | int | None) -> Tensor:
        """x: (b, l, d) -> (b, l, d); `layer_inputs` (pos, key_padding_mask, always_active) reach every
        layer unchanged, as `EncoderLayer.forward` documents them."""
        for layer in self.layers:
            x = layer(x, **layer_inputs)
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
        self_attention: InnerAttention,
        cross_attention: InnerAttention,
        spec: LayerSpec | None = None,
    ):
        """Args:
        dim: d, the token width.
        self_attention, cross_attention: the inner attentions (dense or saliency) of the two attentions.
        spec: heads, feed-forward, dropout and norm placement; None = defaults.
        """
        super().__init__()
        spec = spec or LayerSpec()
        self.self_attn = MultiHeadAttention(dim, heads=spec.heads, attention=self_attention)
        self.cross_attn = MultiHeadAttention(dim, heads=spec.heads, attention=cross_attention)
        self.ff = spec.feed_forward(dim)
        self.self_attn_residual = spec.residual(dim)
        self.cross_attn_residual = spec.residual(dim)
        self.ff_residual = spec.residual(dim)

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
        cross: list[MultiHeadAttentionOutput] = []  # the cross-attention's weights, kept for the output

        def attend_queries(y: Tensor) -> Tensor:
            qk = _with_pos(y, query_pos)
            return self.self_attn(qk, qk, y).out

        def attend_memory(y: Tensor) -> Tensor:
            keys = _with_pos(memory, memory_pos)
            cross.append(self.cross_attn(_with_pos(y, query_pos), keys, memory, need_weights=need_weights))
            return cross[0].out

        x = self.self_attn_residual(x, attend_queries)
        x = self.cross_attn_residual(x, attend_memory)
        x = self.ff_residual(x, self.ff)
        return DecoderLayerOutput(out=x, cross_weights=cross[0].weights, cross_active=cross[0].active)
