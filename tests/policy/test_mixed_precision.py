"""focal_cvae under mixed precision: CPU bf16 autocast (what `lerobot-train --policy.use_amp=true` runs on
the CPU), CUDA's autocast policy emulated on the CPU in fp16 and bf16, and no host syncs per training step.
"""

import collections

import pytest
import torch
from torch.overrides import TorchFunctionMode

from lerobot_focal.policy.configuration_focal_cvae import SALIENCY_SITES
from lerobot_focal.policy.layers.saliency_attention import SaliencyAttention
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.cuda_autocast import CudaAutocastEmulation
from tests.policy.tiny import make_batch, make_config, make_features

# Normalised actions of the tiny model are O(1); half precision keeps about 3 significant digits, and the
# errors of a few layers add up.
ACTION_ATOL = {torch.float16: 0.02, torch.bfloat16: 0.1}
VARIANTS = {
    "all_sites": {"saliency_sites": SALIENCY_SITES},
    "default_sites": {},
    "dense": {"use_saliency": False},
    "rgb_only": {"depth": False},
}


def _policy(variant: str) -> FocalCVAEPolicy:
    """The tiny policy at 64x96 frames (RGB map 2x3, depth map 1x2): half precision runs slowly here."""
    overrides = dict(VARIANTS[variant])
    depth = overrides.pop("depth", True)
    config = make_config(depth=depth, **overrides)
    config.input_features = make_features(depth=depth, hw=(64, 96))
    torch.manual_seed(0)
    return FocalCVAEPolicy(config)


def _loss(policy, batch, context):
    torch.manual_seed(1)  # the same posterior noise and dropout masks in every precision
    with context:
        return policy(batch)


def _actions(policy, batch, context):
    policy.eval()
    with context:
        actions = policy.predict_action_chunk(batch)
    policy.train()
    return actions.float()


# fp16 convolutions are slow on the CPU (no fast kernels): fp16 covers every saliency site and the RGB-only
# network, bf16 every variant.
CUDA_CASES = [(v, torch.bfloat16) for v in VARIANTS] + [(v, torch.float16) for v in ("all_sites", "rgb_only")]


@pytest.mark.parametrize(("variant", "dtype"), CUDA_CASES, ids=[f"{v}-{str(d)[6:]}" for v, d in CUDA_CASES])
def test_training_and_inference_run_under_cuda_autocast_rules(variant, dtype):
    policy = _policy(variant)
    batch = make_batch(policy.config)
    obs = make_batch(policy.config, with_action=False)
    fp32_loss, _ = _loss(policy, batch, torch.no_grad())
    loss, terms = _loss(policy, batch, CudaAutocastEmulation(dtype))
    assert loss.dtype == torch.float32 and torch.isfinite(loss)
    assert all(isinstance(v, float) for v in terms.values())
    loss.backward()
    grads = [p.grad for p in policy.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    torch.testing.assert_close(loss.detach(), fp32_loss, rtol=0.05, atol=0)
    low = _actions(policy, obs, CudaAutocastEmulation(dtype))
    full = _actions(policy, obs, torch.no_grad())
    assert torch.isfinite(low).all()
    torch.testing.assert_close(low, full, atol=ACTION_ATOL[dtype], rtol=0)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_cpu_bf16_autocast_stays_close_to_fp32(variant):
    policy = _policy(variant)
    batch = make_batch(policy.config)
    obs = make_batch(policy.config, with_action=False)
    autocast = torch.autocast("cpu", dtype=torch.bfloat16)
    fp32_loss, _ = _loss(policy, batch, torch.no_grad())
    loss, _ = _loss(policy, batch, autocast)
    assert loss.dtype == torch.float32 and torch.isfinite(loss)
    torch.testing.assert_close(loss.detach(), fp32_loss, rtol=0.05, atol=0)
    bf16 = _actions(policy, obs, torch.autocast("cpu", dtype=torch.bfloat16))
    torch.testing.assert_close(bf16, _actions(policy, obs, torch.no_grad()), atol=0.1, rtol=0)


@pytest.mark.parametrize(
    "context",
    [
        lambda: torch.autocast("cpu", dtype=torch.bfloat16),
        lambda: CudaAutocastEmulation(torch.float16),
        lambda: CudaAutocastEmulation(torch.bfloat16),
    ],
    ids=["cpu_bf16", "cuda_fp16", "cuda_bf16"],
)
def test_saliency_selects_the_same_queries_as_fp32_when_they_stand_out(context):
    # 40 queries, u = ceil(ln 40) = 4 with factor 1: queries 3, 11, 25 and 38 point along the keys'
    # direction of spread, the rest are small and random, so their saliency is far apart.
    gen = torch.Generator().manual_seed(0)
    b, h, lq, lk, d = 2, 2, 40, 30, 16
    k = torch.randn(b, h, lk, d, generator=gen)
    q = 0.05 * torch.randn(b, h, lq, d, generator=gen)
    salient = [3, 11, 25, 38]
    q[:, :, salient] = 3 * k[:, :, :1]  # aligned with one key: a large max, a small mean
    v = torch.randn(b, h, lk, d, generator=gen)
    proj = torch.nn.Linear(d, d)  # a matmul, so that autocast lowers q, k and v as a layer would
    attn = SaliencyAttention(saliency_factor=1.0)
    with torch.no_grad():
        full = attn(proj(q), proj(k), proj(v))
        with context():
            low = attn(proj(q), proj(k), proj(v))
    assert full.active[..., salient].all() and full.active.sum(-1).eq(4).all()
    assert torch.equal(low.active, full.active)


T = torch.Tensor
# Calls that copy a device tensor's value to the host (a sync on an accelerator).
HOST_READS = {
    T.item,
    T.tolist,
    T.__bool__,
    T.__int__,
    T.__float__,
    T.__index__,
    T.nonzero,
    torch.nonzero,
    T.cpu,
}
HOST_READS |= {T.numpy, torch.masked_select, T.masked_select}


class HostReads(TorchFunctionMode):
    """Counts the host reads of tensors (and boolean-mask indexing, which needs a count) in a block."""

    def __init__(self):
        super().__init__()
        self.calls = collections.Counter()

    def __torch_function__(self, func, types, args=(), kwargs=None):
        if func in HOST_READS:
            self.calls[func.__name__] += 1
        if func is T.__getitem__:
            index = args[1] if isinstance(args[1], tuple) else (args[1],)
            if any(isinstance(i, T) and i.dtype == torch.bool for i in index):
                self.calls["bool_index"] += 1
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_a_training_step_reads_one_value_set_from_the_device(variant, monkeypatch):
    policy = _policy(variant)
    batch = make_batch(policy.config)
    policy(batch)[0].backward()  # first step: per-shape constants are built here
    made_on_host = []
    real_tensor = torch.tensor
    monkeypatch.setattr(torch, "tensor", lambda *a, **kw: made_on_host.append(a) or real_tensor(*a, **kw))
    reads = HostReads()
    with reads:
        loss, _ = policy(batch)
        loss.backward()
    # The one read is the logged loss terms, fetched together (they also serve the finiteness check).
    assert reads.calls == {"tolist": 1}
    assert made_on_host == []


def test_actions_are_float32_under_bf16_autocast():
    # lerobot-eval of a checkpoint trained with use_amp runs the policy under autocast and hands the
    # action to numpy, which has no bfloat16.
    config = make_config()
    policy = FocalCVAEPolicy(config).eval()
    batch = make_batch(config, with_action=False)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        action = policy.select_action(batch)
        chunk = policy.predict_action_chunk(batch)
    assert action.dtype == torch.float32 and chunk.dtype == torch.float32
    action.numpy()
