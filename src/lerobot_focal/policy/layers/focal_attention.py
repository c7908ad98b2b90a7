"""Focal attention: DAT-style deformable attention with a PConv offset network (paper III.B, eq. 1-2).

Every position of the query map attends to a small set of points sampled from the key/value map::

    q = x W_q                                   queries from every position of x      (B, HW, C)
    dp = tanh(theta_offset(pool_r(q))) * s      bounded 2-D offsets on the Hg x Wg grid
    x~ = grid_sample(kv_map, p + dp)            bilinear features at reference + offset (B, Hg*Wg, C)
    k~ = x~ W_k,  v~ = x~ W_v
    z^m = softmax(q^m k~^m^T / sqrt(d) + phi(B^; R)) v~^m                            (eq. 2)

``theta_offset`` is PConv -> GELU -> 1x1 conv (2 channels per offset group). The key/value map is ``x``
itself (focal self-attention) or, when ``context`` is given, the feature map of the other modality
(focal cross-attention); the offsets always come from the queries, the reference grid follows the
key/value map: Hg x Wg = ceil(H_kv / r) x ceil(W_kv / r), with r lowered (down to 1) while that grid
would have fewer than ``min_points`` points.

Choices where the paper is silent, and why:

- Downsampling by r is adaptive average pooling of the query map to Hg x Wg, before the PConv. It
  handles maps not divisible by r (7 x 9 with r = 2 gives a 4 x 5 grid) and the cross-modal case where
  the grid follows a context map of another size; for divisible sizes it equals r x r average pooling.
- Offsets are in normalised units, ``tanh(raw) * offset_range_factor * offset_scale(Hg, Wg)``: with the
  default factor 2 a point moves at most one reference spacing along each axis (DAT's bound). The bound
  is also cut to the room between the reference point and the map's edge in the direction it moves
  (:func:`in_map_offsets`), so a sampling point never leaves the map. With DAT's zero padding a point
  outside samples zeros - feature, key position and bias gradient all vanish and nothing brings it
  back; on the small maps of 120 x 160 frames most points ended there (measured: 50-100%).
- Small maps keep a sensible grid: r is the largest factor <= ``downsample_factor`` whose grid still has
  ``min_points`` points (or the whole map when it is smaller). A 4 x 5 map with r = 2 would leave a 2 x 3
  grid - 6 keys for 20 queries - so it is sampled at r = 1.
- The offset network's last 1x1 conv starts at zero (as Deformable DETR does for its sampling
  offsets), so training starts from the uniform reference grid.
- ``offset_groups`` G (1 by default, or up to ``heads``): each group of C / G channels is sampled at its
  own points, and heads are assigned to groups in order; G = 1 shares one set of points by all heads.
- The relative-position bias table ``rpe_table`` (heads, 2 Th - 1, 2 Tw - 1) is sampled bilinearly at
  the displacement between each query's pixel centre and each sampling point (DAT). Both maps are
  normalised to [-1, 1] over the same field of view, so displacements are meaningful across modalities
  whose maps differ in size.
- Sampling geometry is at least fp32 whatever the autocast dtype: the reference grids and offset bounds (built
  once per map size and device, so a step copies nothing from the host), the offsets, and both
  ``grid_sample`` calls (features and the relative-position table), which run with autocast off. In
  bf16 a table coordinate would be off by a sizeable fraction of a cell.
- ``query_pos`` / ``key_pos`` are added to the projected q and k (the paper adds position embeddings
  to the Q and K matrices in the cross stage); ``key_pos`` is given per key/value-map position and
  sampled at the same points as the features. The offsets are predicted from q before the embedding
  is added (eq. 1: dp = theta_offset(q), q = x W_q).

Axis legend: b - batch, c - channels, h/w - query map height/width, g - offset groups, n - sampled points
(Hg * Wg), i - query tokens (H * W), xy - (x, y) coordinates, m - heads, d - head dim.
"""

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F  # noqa: N812
from einops import rearrange
from torch import Tensor, nn

from lerobot_focal.policy.layers.grids import displacement_to_table_coords, offset_scale, reference_points
from lerobot_focal.policy.layers.partial_conv import PartialConv2d


class FocalAttentionOutput(NamedTuple):
    """Focal attention output with its sampling positions (for visualisation and tests).

    Attributes:
        out: (B, H*W, C) output tokens.
        sampling_points: (B, G, Hg, Wg, 2) normalised (x, y) sampling positions (reference + offset).
        reference_points: (Hg, Wg, 2) the uniform reference grid, normalised (x, y).
    """

    out: Tensor
    sampling_points: Tensor
    reference_points: Tensor


def in_map_offsets(direction: Tensor, reference: Tensor, bound: Tensor) -> Tensor:
    """Offsets ``direction * range`` whose range is ``bound`` cut to the room left to the map's edge.

    Args:
        direction: (..., Hg, Wg, 2) values in [-1, 1] (tanh of the raw offsets).
        reference: (Hg, Wg, 2) normalised reference points in [-1, 1].
        bound: (2,) the largest offset along x and y.

    Returns:
        (..., Hg, Wg, 2) offsets with ``reference + offsets`` in [-1, 1]; each point can always move
        inwards, so its gradient never vanishes at the edge.
    """
    room_up = torch.minimum(bound, 1.0 - reference)  # room towards +1
    room_down = torch.minimum(bound, 1.0 + reference)  # room towards -1
    # = direction * room_up for direction > 0, direction * room_down below; at 0 the slope is the mean
    # room, which is > 0 on every edge (a plain where() would pick the outward side, slope 0, on one).
    return direction * (room_up + room_down) / 2 + direction.abs() * (room_up - room_down) / 2


def _check_pos(pos: Tensor | None, name: str, batch: int, length: int, dim: int) -> Tensor | None:
    if pos is None:
        return None
    if pos.dim() != 3 or pos.shape[0] not in (1, batch) or pos.shape[1:] != (length, dim):
        raise ValueError(f"`{name}` must be (B or 1, {length}, {dim}). Got {tuple(pos.shape)}.")
    return pos.expand(batch, -1, -1)


class FocalAttention(nn.Module):
    """Deformable multi-head attention over points sampled around a reference grid (eq. 1-2)."""

    def __init__(
        self,
        dim: int,
        *,
        heads: int = 8,
        downsample_factor: int = 2,
        offset_range_factor: float = 2.0,
        pconv_n_div: int = 4,
        rpe_table_size: tuple[int, int] = (15, 20),
        dropout: float = 0.0,
        offset_groups: int = 1,
        min_points: int = 16,
    ):
        """Args:
        dim: C, channels of the query and key/value maps (divisible by ``heads`` and ``offset_groups``).
        heads: number of attention heads.
        downsample_factor: r; the reference grid is ceil(H_kv / r) x ceil(W_kv / r).
        offset_range_factor: bound of the offsets in half reference spacings (2 = one spacing).
        pconv_n_div: the offset network's PConv convolves ``dim // pconv_n_div`` channels.
        rpe_table_size: (Th, Tw), the map size the relative-position table resolves at pixel level
            (15 x 20 for ResNet maps of 480 x 640 frames); other map sizes interpolate it.
        dropout: dropout probability on the attention weights (training only).
        offset_groups: G, groups of channels with their own sampling points (must divide ``heads``).
        min_points: the fewest reference points per map; r is lowered until the grid has them (or is the
            whole map).
        """
        super().__init__()
        if dim % heads != 0:
            raise ValueError(f"`dim` must be divisible by `heads`. Got dim={dim!r}, heads={heads!r}.")
        if offset_groups < 1 or heads % offset_groups != 0:
            raise ValueError(
                f"`offset_groups` must be >= 1 and divide `heads`. Got offset_groups={offset_groups!r}, "
                f"heads={heads!r}."
            )
        if not isinstance(downsample_factor, int) or downsample_factor < 1:
            raise ValueError(f"`downsample_factor` must be an int >= 1. Got {downsample_factor!r}.")
        if not isinstance(min_points, int) or min_points < 1:
            raise ValueError(f"`min_points` must be an int >= 1. Got {min_points!r}.")
        if offset_range_factor <= 0:
            raise ValueError(f"`offset_range_factor` must be > 0. Got {offset_range_factor!r}.")
        if len(rpe_table_size) != 2 or min(rpe_table_size) < 1:
            raise ValueError(f"`rpe_table_size` must be (height, width) >= 1. Got {rpe_table_size!r}.")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"`dropout` must be in [0, 1). Got {dropout!r}.")
        self.dim = dim
        self.heads = heads
        self.offset_groups = offset_groups
        self.downsample_factor = downsample_factor
        self.min_points = min_points
        self.offset_range_factor = offset_range_factor
        self.dropout = dropout

        self.to_q = nn.Linear(dim, dim)
        self.to_k = nn.Linear(dim, dim)
        self.to_v = nn.Linear(dim, dim)
        self.to_out = nn.Linear(dim, dim)
        self.offset_net = nn.Sequential(
            PartialConv2d(dim, n_div=pconv_n_div),
            nn.GELU(),
            nn.Conv2d(dim, 2 * offset_groups, kernel_size=1),
        )
        nn.init.zeros_(self.offset_net[-1].weight)
        nn.init.zeros_(self.offset_net[-1].bias)
        table_h, table_w = rpe_table_size
        self.rpe_table = nn.Parameter(torch.empty(heads, 2 * table_h - 1, 2 * table_w - 1))
        nn.init.trunc_normal_(self.rpe_table, std=0.02)
        # ("grid" or "bound", height, width, device, dtype) -> the constant: built once, not state.
        self._constants: dict[tuple, Tensor] = {}

    def grid_size(self, height: int, width: int) -> tuple[int, int]:
        """(Hg, Wg) = (ceil(height / r), ceil(width / r)) for a key/value map of that size, r the largest
        factor <= ``downsample_factor`` that leaves at least ``min(min_points, height * width)`` points."""
        wanted = min(self.min_points, height * width)
        for r in range(self.downsample_factor, 0, -1):
            grid = math.ceil(height / r), math.ceil(width / r)
            if grid[0] * grid[1] >= wanted:
                return grid
        return height, width

    def forward(
        self,
        x: Tensor,
        *,
        context: Tensor | None = None,
        query_pos: Tensor | None = None,
        key_pos: Tensor | None = None,
        return_sampling_points: bool = False,
    ) -> Tensor | FocalAttentionOutput:
        """Attend every position of ``x`` to points sampled from ``x`` (or from ``context``).

        Args:
            x: (B, C, H, W) query feature map.
            context: (B, C, H', W') key/value map of the other modality (cross-modal variant); None
                samples ``x`` itself.
            query_pos: (B or 1, H*W, C) embedding added to the query tokens.
            key_pos: (B or 1, H_kv*W_kv, C) embedding of the key/value map positions, sampled at the
                same points and added to the keys.
            return_sampling_points: return a :class:`FocalAttentionOutput` instead of the tokens.

        Returns:
            (B, H*W, C) tokens, or FocalAttentionOutput(out, sampling_points (B, G, Hg, Wg, 2),
            reference_points (Hg, Wg, 2)).
        """
        if x.dim() != 4 or x.shape[1] != self.dim:
            raise ValueError(f"`x` must be (B, {self.dim}, H, W). Got {tuple(x.shape)}.")
        b, _, h, w = x.shape
        kv_map = x if context is None else context
        if kv_map.dim() != 4 or kv_map.shape[:2] != (b, self.dim):
            raise ValueError(f"`context` must be (B={b}, {self.dim}, H', W'). Got {tuple(kv_map.shape)}.")
        kv_h, kv_w = kv_map.shape[-2:]
        grid_h, grid_w = self.grid_size(kv_h, kv_w)
        query_pos = _check_pos(query_pos, "query_pos", b, h * w, self.dim)
        key_pos = _check_pos(key_pos, "key_pos", b, kv_h * kv_w, self.dim)
        g = self.offset_groups

        # Queries from every position; offsets from the queries pooled to the reference grid.
        q = self.to_q(rearrange(x, "b c h w -> b (h w) c"))  # (b, i, c)
        # contiguous(): the rearranged map is channels-last in memory, and oneDNN's convolution backward
        # then returns the offset convolutions' weight gradients channels-last too, against the
        # parameters' own layout (DDP's "Grad strides do not match bucket view strides").
        q_map = rearrange(q, "b (h w) c -> b c h w", h=h, w=w).contiguous()
        raw = self.offset_net(F.adaptive_avg_pool2d(q_map, (grid_h, grid_w)))  # (b, 2g, Hg, Wg)
        raw = rearrange(raw, "b (g xy) gh gw -> b g gh gw xy", g=g, xy=2)
        geometry = torch.promote_types(x.dtype, torch.float32)  # fp32 at least, fp64 kept
        reference = self._reference(grid_h, grid_w, x.device, geometry)  # (Hg, Wg, 2)
        bound = self._bound(grid_h, grid_w, x.device, geometry)
        offsets = in_map_offsets(raw.to(geometry).tanh(), reference, bound)
        points = reference + offsets  # (b, g, Hg, Wg, 2), inside [-1, 1]

        # Bilinear features (and key position embeddings) at reference + offset; x/y order for grid_sample.
        flat_points = rearrange(points, "b g gh gw xy -> (b g) gh gw xy")
        sampled = self._sample(kv_map, flat_points)  # (b, n, c)
        k, v = self.to_k(sampled), self.to_v(sampled)
        if key_pos is not None:
            key_pos_map = rearrange(key_pos, "b (h w) c -> b c h w", h=kv_h, w=kv_w)
            k = k + self._sample(key_pos_map, flat_points)
        if query_pos is not None:
            q = q + query_pos

        # phi(B^; R): the relative-position table sampled at query-to-point displacements.
        query_grid = self._reference(h, w, x.device, geometry).reshape(1, 1, h * w, 1, 2)
        displacement = query_grid - rearrange(points, "b g gh gw xy -> b g 1 (gh gw) xy")  # (b, g, i, n, 2)
        table = rearrange(self.rpe_table, "(g m) th tw -> g m th tw", g=g)
        table = table.unsqueeze(0).expand(b, -1, -1, -1, -1).reshape(b * g, -1, *table.shape[-2:])
        with torch.autocast(x.device.type, enabled=False):
            bias = F.grid_sample(
                table.to(geometry),
                rearrange(displacement_to_table_coords(displacement), "b g i n xy -> (b g) i n xy"),
                mode="bilinear",
                align_corners=True,
            )  # (b g, m, i, n)
        bias = rearrange(bias, "(b g) m i n -> b (g m) i n", b=b)

        q, k, v = (rearrange(t, "b n (m d) -> b m n d", m=self.heads) for t in (q, k, v))
        p = self.dropout if self.training else 0.0
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=bias.to(q.dtype), dropout_p=p)
        out = self.to_out(rearrange(out, "b m i d -> b i (m d)"))  # (b, i, c)
        if return_sampling_points:
            return FocalAttentionOutput(out, points, reference)
        return out

    def _sample(self, feature_map: Tensor, flat_points: Tensor) -> Tensor:
        """Sample each channel group of (B, C, H, W) at its (B*G, Hg, Wg, 2) points -> (B, Hg*Wg, C)."""
        g = self.offset_groups
        grouped = rearrange(feature_map, "b (g c) h w -> (b g) c h w", g=g)
        with torch.autocast(feature_map.device.type, enabled=False):
            sampled = F.grid_sample(
                grouped.to(flat_points.dtype),
                flat_points,
                mode="bilinear",
                padding_mode="zeros",
                align_corners=True,
            )
        # Back to the map's dtype: the fp32 part is where the points fall, not the features' width.
        return rearrange(sampled.to(feature_map.dtype), "(b g) c gh gw -> b (gh gw) (g c)", g=g)

    def _reference(self, height: int, width: int, device: torch.device, dtype: torch.dtype) -> Tensor:
        """The (height, width, 2) reference grid of a map of that size, built once per device and dtype."""
        key = ("grid", height, width, device, dtype)
        if key not in self._constants:
            self._constants[key] = reference_points(height, width, device=device, dtype=dtype)
        return self._constants[key]

    def _bound(self, grid_height: int, grid_width: int, device: torch.device, dtype: torch.dtype) -> Tensor:
        """The (2,) offset bound, offset_range_factor * offset_scale, of a reference grid."""
        key = ("bound", grid_height, grid_width, device, dtype)
        if key not in self._constants:
            scale = offset_scale(grid_height, grid_width, device=device, dtype=dtype)
            self._constants[key] = self.offset_range_factor * scale
        return self._constants[key]
