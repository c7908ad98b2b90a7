"""ResNet trunks for the RGB stream (3 channels) and the depth stream (1 channel).

Built like LeRobot ACT's backbone: a torchvision ResNet with frozen batch norm, cut after ``layer4``
with torchvision's ``IntermediateLayerGetter`` (no average pooling, no classifier). For inputs with
other than 3 channels (depth maps) the stem convolution is replaced; with pretrained weights its filters
start as the RGB filters summed over colour channels (divided by the channel count), so a grey image
gets the same first-layer response as the RGB image it came from.

Axis legend: b - batch, c - channels, h/w - image height/width.
"""

from typing import Final

import torch
import torchvision
from torch import Tensor, nn
from torchvision.models._utils import IntermediateLayerGetter
from torchvision.ops.misc import FrozenBatchNorm2d

RESNET_NAMES: Final = ("resnet18", "resnet34", "resnet50")
DILATABLE_NAMES: Final = ("resnet50",)


class ResNetTrunk(nn.Module):
    """torchvision ResNet up to ``layer4``: (B, C_in, H, W) -> (B, out_channels, H / 32, W / 32)."""

    def __init__(
        self,
        *,
        name: str = "resnet18",
        in_channels: int = 3,
        weights: str | None = None,
        replace_final_stride_with_dilation: bool = False,
    ):
        """Args:
        name: torchvision ResNet, one of ``RESNET_NAMES``.
        in_channels: input channels (3 for RGB, 1 for depth).
        weights: torchvision weights name such as ``"ResNet18_Weights.IMAGENET1K_V1"``, or None for
            random initialisation (nothing is downloaded).
        replace_final_stride_with_dilation: dilate ``layer4`` instead of striding it (output H / 16);
            resnet50 only.
        """
        super().__init__()
        if name not in RESNET_NAMES:
            raise ValueError(f"`name` must be one of {list(RESNET_NAMES)}. Got {name!r}.")
        if in_channels < 1:
            raise ValueError(f"`in_channels` must be >= 1. Got {in_channels!r}.")
        if replace_final_stride_with_dilation and name not in DILATABLE_NAMES:
            # torchvision's BasicBlock (resnet18/34) cannot dilate.
            raise ValueError(
                f"`replace_final_stride_with_dilation` needs a bottleneck ResNet {list(DILATABLE_NAMES)}. "
                f"Got name={name!r}."
            )
        try:
            model = getattr(torchvision.models, name)(
                weights=weights,
                replace_stride_with_dilation=[False, False, replace_final_stride_with_dilation],
                norm_layer=FrozenBatchNorm2d,
            )
        except OSError as err:  # URLError, HTTPError, DNS failures and timeouts are all OSErrors
            raise RuntimeError(
                f"The backbone weights {weights!r} for {name} could not be downloaded ({err}). "
                "Pass `pretrained_backbone_weights=None` to train the backbone from scratch, or make the "
                "weights available in the torch hub cache ($TORCH_HOME/hub/checkpoints)."
            ) from err
        if in_channels != 3:
            model.conv1 = _stem_for_channels(model.conv1, in_channels, pretrained=weights is not None)
        self.in_channels = in_channels
        self.out_channels: int = model.fc.in_features
        self.downsampling: int = 16 if replace_final_stride_with_dilation else 32
        self.body = IntermediateLayerGetter(model, return_layers={"layer4": "feature_map"})

    def forward(self, x: Tensor) -> Tensor:
        """Args:
            x: (B, C_in, H, W) images.

        Returns:
            (B, out_channels, ceil(H / 32), ceil(W / 32)) feature map (H / 16 with dilation).
        """
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"ResNetTrunk expects (B, {self.in_channels}, H, W). Got {tuple(x.shape)}.")
        return self.body(x)["feature_map"]


def _stem_for_channels(conv: nn.Conv2d, in_channels: int, *, pretrained: bool) -> nn.Conv2d:
    """A copy of the stem conv for ``in_channels`` inputs; pretrained filters are summed over RGB."""
    stem = nn.Conv2d(
        in_channels,
        conv.out_channels,
        kernel_size=conv.kernel_size,
        stride=conv.stride,
        padding=conv.padding,
        bias=conv.bias is not None,
    )
    if pretrained:
        with torch.no_grad():
            summed = conv.weight.sum(dim=1, keepdim=True) / in_channels  # (out, 1, k, k)
            stem.weight.copy_(summed.expand(-1, in_channels, -1, -1))
    return stem
