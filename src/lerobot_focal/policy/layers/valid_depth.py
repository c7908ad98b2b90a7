"""Depth standardised over its valid pixels, with holes marked by a validity channel.

A depth sensor writes 0 where it has no reading, and in the sim cube demos most pixels are such holes
(the void around the table). Statistics that count holes as distances put the mean nearer than any
surface and inflate the std, so the scene's relief shrinks to a fraction of a standard deviation; a hole
imputed with that mean looks like a real surface. This layer keeps both apart: the depth channel is
standardised with the mean and std of valid pixels only, holes are 0 in it, and a second channel says
which pixels hold a reading.

The statistics are buffers (saved with the checkpoint), accumulated only in training mode as an exact
cumulative average over every valid pixel seen: float64 sums of x and x^2 and their count, as
``nn.BatchNorm2d(momentum=None)`` keeps its running statistics but over the valid pixels only, and
applied at once, so the first training batch is standardised with its own statistics. Under DDP, whose
forward broadcasts rank 0's buffers, they are the statistics of rank 0's batches.

Axis legend: b - batch, h/w - height/width.
"""

import torch
from torch import Tensor, nn


class ValidDepthNorm(nn.Module):
    """(B, 1, H, W) depth with holes at exactly 0 -> (B, 2, H, W): [standardised depth (0 at holes),
    validity mask (1 reading, 0 hole)]."""

    def __init__(self, *, eps: float = 1e-5):
        """Args:
        eps: added to the variance before its square root, as in batch norm (depth units squared).
        """
        super().__init__()
        self.eps = eps
        # Valid pixels seen in training, and the sums of their depth and squared depth.
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("total", torch.zeros((), dtype=torch.float64))
        self.register_buffer("total_sq", torch.zeros((), dtype=torch.float64))

    @property
    def mean(self) -> Tensor:
        """() float64: the mean depth of the valid pixels seen (0 before any)."""
        return self.total / self.count.clamp_min(1)

    @property
    def var(self) -> Tensor:
        """() float64: their population variance (numpy's default, ddof=0)."""
        return (self.total_sq / self.count.clamp_min(1) - self.mean.square()).clamp_min(0)

    @property
    def std(self) -> Tensor:
        """() float64: their population standard deviation."""
        return self.var.sqrt()

    def forward(self, depth: Tensor) -> Tensor:
        """Args:
            depth: (B, 1, H, W), holes exactly 0 (the preprocessor's "no reading"), readings > 0.

        Returns:
            (B, 2, H, W) in the input's dtype: where(valid, (depth - mean) / std, 0) and the mask.

        Raises:
            RuntimeError: in eval mode before any training batch (no statistics to standardise with).
        """
        if depth.dim() != 4 or depth.shape[1] != 1:
            raise ValueError(f"ValidDepthNorm expects (B, 1, H, W) depth. Got {tuple(depth.shape)}.")
        valid = depth > 0
        if self.training:
            with torch.no_grad():
                x = torch.where(valid, depth.detach().double(), 0.0)
                self.count += valid.sum(dtype=torch.float64)
                self.total += x.sum()
                self.total_sq += x.square().sum()
        elif not bool(self.count > 0):  # one host sync per inference call
            raise RuntimeError(
                "ValidDepthNorm has no depth statistics: it collects them over the valid pixels of training "
                "batches (`depth_normalization='valid'`). Train the policy (or load a trained checkpoint) "
                "before evaluating it."
            )
        mean = self.mean.to(depth.dtype)
        std = (self.var + self.eps).sqrt().to(depth.dtype)
        standardised = torch.where(valid, (depth - mean) / std, 0.0)
        return torch.cat([standardised, valid.to(depth.dtype)], dim=1)  # (B, 2, H, W)
