"""Mixed focal attention (MFA, paper III.B, Fig. 2): RGB-D fusion into the visual tokens F_v.

::

    rgb (B, C, H, W) ----> focal self-attn + FFN --+--> focal cross-attn (q: rgb,   kv: depth) + FFN --> rgb tokens
                                                   |            ^ position embeddings on Q and K
    depth (B, C, H', W') -> focal self-attn + FFN -+--> focal cross-attn (q: depth, kv: rgb)   + FFN --> depth tokens

    F_v = concat(rgb tokens (H*W), depth tokens (H'*W'))            (B, H*W + H'*W', C)

Both stages use :class:`FocalAttention`, so the cross stage stays sparse too: each RGB position attends
to a few points sampled from the depth map and vice versa; both cross-attentions read the outputs of
the self-attention stage. The self-attention stage carries no absolute position embedding (its
relative-position bias already encodes geometry); the cross stage adds the caller's embeddings to Q
and K as the paper describes. Every block is post-norm with a ReLU feed-forward, like the encoder layer
of ACT (the baseline the paper builds on). RGB and depth maps may differ in size (e.g. depth at half
resolution): displacements are measured in normalised coordinates over the same field of view.

Axis legend: b - batch, c - channels, h/w - RGB map size, h'/w' - depth map size, l - tokens.
"""

from dataclasses import dataclass, fields

import torch
from einops import rearrange
from torch import Tensor, nn

from lerobot_focal.policy.layers.focal_attention import FocalAttention
from lerobot_focal.policy.layers.gate import TanhGate
from lerobot_focal.policy.layers.transformer import FeedForward, Residual


@dataclass(frozen=True)
class FocalSpec:
    """Settings shared by every focal attention of an MFA module (see :class:`FocalAttention`).

    Attributes:
        heads: attention heads.
        downsample_factor: r, reference grid = ceil(H / r) x ceil(W / r).
        offset_range_factor: offset bound in half reference spacings.
        pconv_n_div: PConv convolves ``dim // pconv_n_div`` channels in the offset networks.
        rpe_table_size: (Th, Tw) of the relative-position tables.
        min_points: the fewest reference points per map (r is lowered on small maps).
    """

    heads: int = 8
    downsample_factor: int = 2
    offset_range_factor: float = 2.0
    pconv_n_div: int = 4
    rpe_table_size: tuple[int, int] = (15, 20)
    min_points: int = 16

    def build(self, dim: int, *, dropout: float = 0.0) -> FocalAttention:
        """A `FocalAttention` of width `dim` with these settings (the fields are its keyword arguments)."""
        settings = {f.name: getattr(self, f.name) for f in fields(self)}
        return FocalAttention(dim, **settings, dropout=dropout)


class FocalBlock(nn.Module):
    """Focal attention + residual + LayerNorm, then FFN + residual + LayerNorm (post-norm, as ACT)."""

    def __init__(
        self,
        dim: int,
        *,
        focal: FocalSpec,
        dim_feedforward: int = 1024,
        dropout: float = 0.1,
        gated: bool = False,
    ):
        """Args: as :class:`MixedFocalAttention`; ``dropout`` is used on the attention weights and both
        residuals; ``gated`` scales the attention's residual by a :class:`TanhGate` that starts closed."""
        super().__init__()
        self.attn = focal.build(dim, dropout=dropout)
        self.gate = TanhGate() if gated else None
        self.ff = FeedForward(dim, hidden_dim=dim_feedforward, activation="relu", dropout=dropout)
        self.attn_residual = Residual(dim, dropout=dropout)
        self.ff_residual = Residual(dim, dropout=dropout)

    def forward(self, x: Tensor, **attention_inputs: Tensor | None) -> Tensor:
        """x: (B, C, H, W) -> (B, H*W, C) tokens; `attention_inputs` (context, query_pos, key_pos) reach
        the focal attention unchanged, as `FocalAttention.forward` documents them."""
        tokens = rearrange(x, "b c h w -> b (h w) c")
        attended = self.attn(x, **attention_inputs)
        if self.gate is not None:
            attended = self.gate(attended)
        tokens = self.attn_residual(tokens, lambda _: attended)
        return self.ff_residual(tokens, self.ff)


class MixedFocalAttention(nn.Module):
    """Focal self-attention per modality, then focal RGB <-> depth cross-attention -> F_v."""

    def __init__(
        self,
        dim: int,
        *,
        focal: FocalSpec | None = None,
        dim_feedforward: int = 1024,
        dropout: float = 0.1,
        use_cross_modal: bool = True,
        use_depth: bool = True,
        gate_depth_into_rgb: bool = False,
    ):
        """Args:
        dim: C, channels of both feature maps (after the backbones' 1x1 input projections).
        focal: the settings of every focal attention (heads, r, offsets, tables); None = defaults.
        dim_feedforward: hidden width of each block's feed-forward network.
        dropout: dropout on attention weights and residual branches.
        use_cross_modal: run the RGB <-> depth cross-attention stage (False: self-attention only and the
            two token sets are concatenated, an ablation).
        use_depth: build the depth modules; False makes an RGB-only module that rejects depth input.
        gate_depth_into_rgb: scale the RGB <- depth cross-attention's residual by a gate that starts
            closed (:class:`TanhGate`), so that at initialisation the RGB tokens carry no depth.
        """
        super().__init__()
        focal = focal or FocalSpec()

        def block(gated: bool = False) -> FocalBlock:
            return FocalBlock(dim, focal=focal, dim_feedforward=dim_feedforward, dropout=dropout, gated=gated)

        self.dim = dim
        self.use_depth = use_depth
        self.use_cross_modal = use_cross_modal and use_depth
        self.rgb_self = block()
        self.depth_self = block() if use_depth else None
        self.rgb_cross = block(gated=gate_depth_into_rgb) if self.use_cross_modal else None
        self.depth_cross = block() if self.use_cross_modal else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Xavier-uniform linear weights, like the transformer layers after it (ACT's init).

        The offset networks keep their zero last layer (training starts on the reference grid), the
        relative-position tables their truncated normal and the PConv its default.
        """
        for module in self.modules():
            if isinstance(module, nn.Linear):
                nn.init.xavier_uniform_(module.weight)
                nn.init.zeros_(module.bias)

    def forward(
        self,
        rgb: Tensor,
        depth: Tensor | None,
        *,
        rgb_pos: Tensor | None = None,
        depth_pos: Tensor | None = None,
    ) -> Tensor:
        """Fuse an RGB and a depth feature map into visual tokens.

        Args:
            rgb: (B, C, H, W) RGB feature map.
            depth: (B, C, H', W') depth feature map, or None for RGB-only (self-attention only).
            rgb_pos: (B or 1, H*W, C) position embedding of the RGB map, added to Q / K in the cross
                stage (it has no use without depth).
            depth_pos: (B or 1, H'*W', C) position embedding of the depth map, same role.

        Returns:
            (B, H*W + H'*W', C) visual tokens F_v, RGB tokens first; (B, H*W, C) when depth is None.
        """
        if rgb.dim() != 4 or rgb.shape[1] != self.dim:
            raise ValueError(f"`rgb` must be (B, {self.dim}, H, W). Got {tuple(rgb.shape)}.")
        if depth is None:
            if depth_pos is not None:
                raise ValueError("`depth_pos` was given without a depth feature map.")
            return self.rgb_self(rgb)
        if not self.use_depth:
            raise ValueError("This MixedFocalAttention was built with use_depth=False; got a depth map.")
        if depth.dim() != 4 or depth.shape[:2] != (rgb.shape[0], self.dim):
            raise ValueError(
                f"`depth` must be (B={rgb.shape[0]}, {self.dim}, H', W'). Got {tuple(depth.shape)}."
            )

        rgb_tokens = self.rgb_self(rgb)  # (b, h*w, c)
        depth_tokens = self.depth_self(depth)  # (b, h'*w', c)
        if not self.use_cross_modal:
            return torch.cat((rgb_tokens, depth_tokens), dim=1)

        rgb_map = rearrange(rgb_tokens, "b (h w) c -> b c h w", h=rgb.shape[2], w=rgb.shape[3])
        depth_map = rearrange(depth_tokens, "b (h w) c -> b c h w", h=depth.shape[2], w=depth.shape[3])
        rgb_out = self.rgb_cross(rgb_map, context=depth_map, query_pos=rgb_pos, key_pos=depth_pos)
        depth_out = self.depth_cross(depth_map, context=rgb_map, query_pos=depth_pos, key_pos=rgb_pos)
        return torch.cat((rgb_out, depth_out), dim=1)  # (b, h*w + h'*w', c)
