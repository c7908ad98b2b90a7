"""ResNet trunks for the RGB stream (3 channels) and the depth stream (1 channel).

Built like LeRobot ACT's backbone: a torchvision ResNet cut after ``layer4`` (or, with ``stages=3``,
after ``layer3``: stride 16, half the channels, a quarter of resnet18's weights) with torchvision's
``IntermediateLayerGetter`` (no average pooling, no classifier). For inputs with other than 3 channels
(depth maps) the stem convolution is replaced; with pretrained weights its filters start as the RGB
filters summed over colour channels (divided by the channel count), so a grey image gets the same
first-layer response as the RGB image it came from; without them it is initialised as torchvision
initialises every ResNet convolution (Kaiming normal, fan-out). Mask channels (``mask_channels``, e.g.
the validity mask of a depth map) come after the image's channels with stem filters that start at zero,
so that at init the trunk computes what it would from the image alone.

Normalisation (``norm``): ACT's frozen batch norm keeps pretrained statistics, but with random weights
a ``FrozenBatchNorm2d`` is the identity, so a trunk trained from scratch would have no normalisation at
all. ``batch_norm`` normalises with the batch's statistics in training and running ones in evaluation
(the policy's default without pretrained weights: it learned faster in the cpu preset's pilot);
``group_norm`` (32 groups, torchvision's init) normalises per sample, the same at any batch size.
Batch norm cannot train on one value per channel (batch 1 with a 1 x 1 final map, e.g. 48 x 64 depth at
half resolution): the trunk says so before torch fails deep inside the ResNet.

Axis legend: b - batch, c - channels, h/w - image height/width.
"""

import contextlib
import contextvars
import math
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Final, Literal

import torch
import torchvision
from torch import Tensor, nn
from torchvision.models._utils import IntermediateLayerGetter
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_focal.constants import RESNET_NAMES, RESNET_STAGES

DILATABLE_NAMES: Final = ("resnet50",)
TrunkNorm = Literal["frozen_batch_norm", "batch_norm", "group_norm"]
TRUNK_NORMS: Final = ("frozen_batch_norm", "batch_norm", "group_norm")
GROUP_NORM_GROUPS: Final = 32
# File suffixes of a local weights file (a torchvision ResNet state dict), as opposed to a torchvision
# weights name such as "ResNet18_Weights.IMAGENET1K_V1".
WEIGHTS_FILE_SUFFIXES: Final = (".pt", ".pth", ".bin", ".safetensors")
_SKIP_WEIGHTS = contextvars.ContextVar("skip_pretrained_weights", default=False)


@contextlib.contextmanager
def weights_from_checkpoint() -> Iterator[None]:
    """Within it, trunks are built without reading their pretrained weights (random init, the same
    norm): a checkpoint being loaded overwrites every weight, so neither a download nor the local
    weights file the policy was first trained from is needed."""
    token = _SKIP_WEIGHTS.set(True)
    try:
        yield
    finally:
        _SKIP_WEIGHTS.reset(token)


def is_weights_file(weights: str | None) -> bool:
    """Whether `weights` names a local file (a path, or a name with a state-dict suffix)."""
    return weights is not None and ("/" in weights or weights.endswith(WEIGHTS_FILE_SUFFIXES))


def load_state_dict_file(path: str) -> dict[str, Tensor]:
    """A torchvision ResNet state dict from a .safetensors file or a torch file (tensors only)."""
    file = Path(path).expanduser()
    if not file.is_file():
        raise FileNotFoundError(
            f"`pretrained_backbone_weights` names the file {path!r}, which does not exist. Give a torchvision "
            "ResNet state dict (.pt, .pth, .bin or .safetensors), a torchvision weights name such as "
            "'ResNet18_Weights.IMAGENET1K_V1', or null for random initialisation."
        )
    if file.suffix == ".safetensors":
        from safetensors.torch import load_file

        return load_file(str(file))
    state = torch.load(file, map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        raise ValueError(
            f"{path} must hold a state dict (parameter name -> tensor). Got {type(state).__name__}."
        )
    return state


def trunk_norm_layer(norm: TrunkNorm) -> type[nn.Module] | partial:
    """The module factory of `norm`: called with a channel count, it builds one norm layer."""
    if norm == "frozen_batch_norm":
        return FrozenBatchNorm2d
    if norm == "batch_norm":
        return nn.BatchNorm2d
    return partial(nn.GroupNorm, GROUP_NORM_GROUPS)


class ResNetTrunk(nn.Module):
    """torchvision ResNet up to ``layer<stages>``: (B, C_in, H, W) -> (B, out_channels, H / s, W / s),
    s = 2 ** (stages + 1): 32 after ``layer4``, 16 after ``layer3``."""

    def __init__(
        self,
        *,
        name: str = "resnet18",
        in_channels: int = 3,
        weights: str | None = None,
        replace_final_stride_with_dilation: bool = False,
        norm: TrunkNorm = "frozen_batch_norm",
        stages: int = 4,
        mask_channels: int = 0,
    ):
        """Args:
        name: torchvision ResNet, one of ``RESNET_NAMES``.
        in_channels: input channels (3 for RGB, 1 for depth).
        weights: torchvision weights name such as ``"ResNet18_Weights.IMAGENET1K_V1"``, a local file
            with a torchvision ResNet state dict (``fc.*`` may be absent; no network needed), or None
            for random initialisation (nothing is downloaded).
        replace_final_stride_with_dilation: dilate ``layer4`` instead of striding it (output H / 16);
            resnet50 only.
        norm: the trunk's normalisation layers, one of ``TRUNK_NORMS`` (see the module docstring).
        stages: residual stages kept, 3 or 4 (``layer3`` or ``layer4`` is the output).
        mask_channels: input channels after the ``in_channels`` image channels that mark which pixels
            hold a reading; their stem filters start at zero.
        """
        super().__init__()
        if name not in RESNET_NAMES:
            raise ValueError(f"`name` must be one of {list(RESNET_NAMES)}. Got {name!r}.")
        if norm not in TRUNK_NORMS:
            raise ValueError(f"`norm` must be one of {list(TRUNK_NORMS)}. Got {norm!r}.")
        if stages not in RESNET_STAGES:
            raise ValueError(f"`stages` must be {' or '.join(map(str, RESNET_STAGES))}. Got {stages!r}.")
        if replace_final_stride_with_dilation and stages != 4:
            raise ValueError("`replace_final_stride_with_dilation` dilates `layer4`: it needs `stages=4`.")
        if in_channels < 1:
            raise ValueError(f"`in_channels` must be >= 1. Got {in_channels!r}.")
        if mask_channels < 0:
            raise ValueError(f"`mask_channels` must be >= 0. Got {mask_channels!r}.")
        if replace_final_stride_with_dilation and name not in DILATABLE_NAMES:
            # torchvision's BasicBlock (resnet18/34) cannot dilate.
            raise ValueError(
                f"`replace_final_stride_with_dilation` needs a bottleneck ResNet {list(DILATABLE_NAMES)}. "
                f"Got name={name!r}."
            )
        if _SKIP_WEIGHTS.get():
            weights = None  # a checkpoint overwrites them (`weights_from_checkpoint`)
        from_file = is_weights_file(weights)
        try:
            model = getattr(torchvision.models, name)(
                weights=None if from_file else weights,
                replace_stride_with_dilation=[False, False, replace_final_stride_with_dilation],
                norm_layer=trunk_norm_layer(norm),
            )
        except OSError as err:  # URLError, HTTPError, DNS failures and timeouts are all OSErrors
            raise RuntimeError(
                f"The backbone weights {weights!r} for {name} could not be downloaded ({err}). "
                "Pass `pretrained_backbone_weights=None` to train the backbone from scratch, or make the "
                "weights available in the torch hub cache ($TORCH_HOME/hub/checkpoints)."
            ) from err
        if from_file:
            _load_resnet_state(model, load_state_dict_file(weights), source=weights)
        if in_channels != 3:
            model.conv1 = _stem_for_channels(model.conv1, in_channels, pretrained=weights is not None)
        if mask_channels:
            model.conv1 = _with_zero_channels(model.conv1, mask_channels)
        self.in_channels = in_channels + mask_channels
        self.norm = norm
        # Every ResNet stage doubles the channels: layer3 has half of layer4's (fc's input).
        self.out_channels: int = model.fc.in_features // 2 ** (4 - stages)
        self.downsampling: int = 16 if replace_final_stride_with_dilation else 2 ** (stages + 1)
        self.body = IntermediateLayerGetter(model, return_layers={f"layer{stages}": "feature_map"})

    def forward(self, x: Tensor) -> Tensor:
        """Args:
            x: (B, C_in, H, W) images, C_in = in_channels + mask_channels.

        Returns:
            (B, out_channels, ceil(H / s), ceil(W / s)) feature map, s = ``downsampling``.
        """
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"ResNetTrunk expects (B, {self.in_channels}, H, W). Got {tuple(x.shape)}.")
        if self.training and self.norm == "batch_norm":
            b, _, h, w = x.shape
            s = self.downsampling
            if b * math.ceil(h / s) * math.ceil(w / s) == 1:
                raise ValueError(
                    f"Batch norm needs more than one value per channel to train; a batch of 1 image of "
                    f"{h} x {w} gives a 1 x 1 map at stride {s}. Train with a batch size >= 2 or larger "
                    "images, or choose a norm that works per sample: `--policy.backbone_norm=group_norm` "
                    f"(trunk norms: {list(TRUNK_NORMS)})."
                )
        return self.body(x)["feature_map"]


def _load_resnet_state(model: nn.Module, state: dict[str, Tensor], *, source: str) -> None:
    """Load a ResNet state dict into `model`; the classifier (`fc.*`) may be missing, nothing else."""
    try:
        missing, unexpected = model.load_state_dict(state, strict=False)
    except RuntimeError as err:  # a tensor of another shape (another ResNet)
        raise ValueError(f"{source} is not a state dict of this ResNet: {err}") from err
    missing = [k for k in missing if not k.startswith("fc.")]
    if missing or unexpected:
        raise ValueError(
            f"{source} is not a state dict of this ResNet: missing {missing[:5]}{'...' if len(missing) > 5 else ''}, "
            f"unexpected {unexpected[:5]}{'...' if len(unexpected) > 5 else ''}. Save it from the same "
            "torchvision model (`torch.save(resnet.state_dict(), path)`)."
        )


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
    else:
        nn.init.kaiming_normal_(stem.weight, mode="fan_out", nonlinearity="relu")  # torchvision's ResNet init
    return stem


def _with_zero_channels(conv: nn.Conv2d, extra: int) -> nn.Conv2d:
    """A copy of the stem conv with `extra` more input channels, whose filters are zero. Built without
    drawing random numbers, so the modules built after it start as they would without the extra channels."""
    stem = nn.utils.skip_init(
        nn.Conv2d,
        conv.in_channels + extra,
        conv.out_channels,
        kernel_size=conv.kernel_size,
        stride=conv.stride,
        padding=conv.padding,
        bias=conv.bias is not None,
    )
    with torch.no_grad():
        zeros = conv.weight.new_zeros(conv.out_channels, extra, *conv.kernel_size)
        stem.weight.copy_(torch.cat([conv.weight, zeros], dim=1))  # (out, in + extra, k, k)
        if conv.bias is not None:
            stem.bias.copy_(conv.bias)
    return stem
