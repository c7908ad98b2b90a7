"""Partial convolution (PConv, FasterNet), the spatial layer of the focal offset network.

A k x k convolution runs over the first ``dim // n_div`` channels only; the other channels pass through
untouched. This keeps the spatial mixing of a convolution at a fraction of its FLOPs and memory traffic,
which is why the paper swaps DAT's depthwise convolution for it (III.B). Implemented in the
split -> conv -> cat form: FasterNet's in-place slice assignment breaks autograd on a tensor that is
reused.

Axis legend: b - batch, c - channels, h - height, w - width.
"""

import torch
from torch import Tensor, nn


class PartialConv2d(nn.Module):
    """Convolve the first ``dim // n_div`` channels, pass the rest through; (B, C, H, W) -> (B, C, H, W)."""

    def __init__(self, dim: int, *, n_div: int = 4, kernel_size: int = 3):
        """Args:
        dim: C, the number of input and output channels.
        n_div: the convolved share is ``dim // n_div`` channels (FasterNet's partial ratio 1 / n_div).
        kernel_size: odd spatial kernel size; "same" padding keeps H and W.
        """
        super().__init__()
        if n_div < 1:
            raise ValueError(f"`n_div` must be >= 1. Got {n_div!r}.")
        conv_dim = dim // n_div
        if conv_dim < 1:
            raise ValueError(
                f"`dim // n_div` must be >= 1 (PConv needs at least one convolved channel). "
                f"Got dim={dim!r}, n_div={n_div!r}."
            )
        if kernel_size < 1 or kernel_size % 2 == 0:
            raise ValueError(f"`kernel_size` must be a positive odd int. Got {kernel_size!r}.")
        self.dim = dim
        self.conv_dim = conv_dim
        self.conv = nn.Conv2d(conv_dim, conv_dim, kernel_size, padding=kernel_size // 2, bias=False)

    def forward(self, x: Tensor) -> Tensor:
        """Args:
            x: (B, C, H, W) with C == dim.

        Returns:
            (B, C, H, W): convolved first ``dim // n_div`` channels, the rest unchanged.
        """
        if x.dim() != 4 or x.shape[1] != self.dim:
            raise ValueError(f"PartialConv2d expects (B, {self.dim}, H, W). Got {tuple(x.shape)}.")
        conv_part, kept = torch.split(x, [self.conv_dim, self.dim - self.conv_dim], dim=1)
        return torch.cat((self.conv(conv_part), kept), dim=1)
