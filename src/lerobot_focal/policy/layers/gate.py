"""A learned scalar gate that starts closed: ``x -> tanh(alpha) * x`` with ``alpha = 0`` at init.

Flamingo's gated cross-attention (Alayrac et al., 2022) adds a new modality to a network this way: at
step 0 the gated path contributes nothing, so the network behaves as it would without it, and the path
opens as far as the loss asks. The gate's own gradient, ``sum(dL/dy * x)``, is not zero at
``alpha = 0``, so it opens without help; Adam then trains the gated branch at its normal step size
whatever the gate's value.
"""

import torch
from torch import Tensor, nn


class TanhGate(nn.Module):
    """``tanh(alpha) * x`` with one learned scalar ``alpha`` (0 at init: the path starts closed)."""

    def __init__(self, init: float = 0.0):
        super().__init__()
        self.alpha = nn.Parameter(torch.tensor(float(init)))

    @property
    def openness(self) -> float:
        """tanh(alpha), the gate's current value in (-1, 1)."""
        return float(torch.tanh(self.alpha.detach()))

    def forward(self, x: Tensor) -> Tensor:
        return torch.tanh(self.alpha).to(x.dtype) * x
