"""CUDA's autocast policy, emulated on the CPU for tests.

CPU autocast casts fewer ops than CUDA's: notably it leaves reductions such as ``sum`` in the input's
dtype, where CUDA's computes them in fp32 and so mixes dtypes that CPU tests never see. This mode applies
CUDA's rules (torch's ``autocast_mode.cpp``, CUDA lists) to every floating tensor, on any device:

- ``LOW``: matmuls, convolutions, linear layers and SDPA run in the low dtype (fp16 or bf16);
- ``FP32``: reductions, softmax, norms, exp/log/pow, losses and ``grid_sample`` run in fp32;
- batch norm keeps its input's dtype with fp32 statistics (cuDNN's mixed kernel): emulated as fp32
  compute cast back to the input dtype;
- everything else runs on whatever dtypes it is given, so a mismatch raises as it would on CUDA.
"""

import torch
import torch.nn.functional as F  # noqa: N812
from torch.overrides import TorchFunctionMode
from torch.utils._pytree import tree_map

Tensor = torch.Tensor
LOW = {
    F.linear,
    F.conv1d,
    F.conv2d,
    torch.conv2d,
    torch.matmul,
    Tensor.matmul,
    Tensor.__matmul__,
    torch.bmm,
    Tensor.bmm,
    torch.mm,
    Tensor.mm,
    torch.einsum,
    torch.baddbmm,
    torch.addmm,
    F.scaled_dot_product_attention,
}
FP32 = {
    torch.sum,
    Tensor.sum,
    F.softmax,
    torch.softmax,
    Tensor.softmax,
    F.log_softmax,
    Tensor.log_softmax,
    F.layer_norm,
    F.group_norm,
    torch.exp,
    Tensor.exp,
    torch.log,
    Tensor.log,
    torch.pow,
    Tensor.pow,
    Tensor.__pow__,
    torch.norm,
    Tensor.norm,
    torch.cumsum,
    Tensor.cumsum,
    torch.prod,
    Tensor.prod,
    torch.logsumexp,
    Tensor.logsumexp,
    torch.rsqrt,
    Tensor.rsqrt,
    torch.reciprocal,
    Tensor.reciprocal,
    F.mse_loss,
    F.l1_loss,
    F.grid_sample,
    F.softplus,
}


class CudaAutocastEmulation(TorchFunctionMode):
    """`with CudaAutocastEmulation(torch.float16): ...` runs the block under CUDA's autocast rules."""

    def __init__(self, dtype: torch.dtype):
        super().__init__()
        self.dtype = dtype

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}

        def cast(to):
            def one(x):
                return x.to(to) if isinstance(x, Tensor) and x.is_floating_point() else x

            return one

        if func in LOW:
            args, kwargs = tree_map(cast(self.dtype), (args, kwargs))
        elif func in FP32:
            args, kwargs = tree_map(cast(torch.float32), (args, kwargs))
        elif func is F.batch_norm:
            x = args[0]
            args, kwargs = tree_map(cast(torch.float32), (args, kwargs))
            return func(*args, **kwargs).to(x.dtype)
        return func(*args, **kwargs)
