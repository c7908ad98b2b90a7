"""Cost of a policy on fixed inputs (paper Table 7): parameters, inference FLOPs, latency, train step time.

FLOPs come from `torch.utils.flop_counter` (matmuls, convolutions, attention), which has no formula for
`grid_sample`, the core of focal attention: `grid_sample_flop` adds one (bilinear: 7 FLOPs per sampled
value and channel, 10 per sampled point for its 4 weights). Elementwise ops are not counted, for any
contender. Latency is the median wall time of `predict_action_chunk` at batch 1 after one warm-up call;
the train step is forward + backward + AdamW step at the training batch size.
"""

import statistics
import time

import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from torch.utils.flop_counter import FlopCounterMode


def synthetic_batch(
    config: PreTrainedConfig, batch_size: int, *, with_action: bool, seed: int = 0
) -> dict[str, torch.Tensor]:
    """Random normalised inputs with the shapes of the policy's features (and an action chunk)."""
    gen = torch.Generator().manual_seed(seed)
    batch = {k: torch.randn(batch_size, *ft.shape, generator=gen) for k, ft in config.input_features.items()}
    if with_action:
        chunk = config.chunk_size
        batch["action"] = torch.randn(batch_size, chunk, *config.action_feature.shape, generator=gen)
        batch["action_is_pad"] = torch.zeros(batch_size, chunk, dtype=torch.bool)
    return batch


def grid_sample_flop(input_shape, grid_shape, *args, out_shape=None, **kwargs) -> int:
    """FLOPs of bilinear `grid_sampler_2d`: input (N, C, H, W), grid (N, Ho, Wo, 2).

    Each output value is w00*f00 + w01*f01 + w10*f10 + w11*f11: 4 multiplications and 3 additions per
    channel. The 4 weights of a point come from its fractional coordinates (unnormalise x and y: 2
    multiply-adds; fractions and their complements: 4; weight products: 4), shared by the channels.
    """
    n, c = input_shape[0], input_shape[1]
    points = grid_shape[1] * grid_shape[2]
    return n * points * (7 * c + 10)


# Counted on top of torch's own formulas (see the module docstring).
EXTRA_FLOP_FORMULAS = {torch.ops.aten.grid_sampler_2d: grid_sample_flop}


def inference_cost(policy: PreTrainedPolicy, repeats: int = 5) -> dict[str, float]:
    """Parameters (M), GFLOPs and median latency (ms) of one `predict_action_chunk` at batch 1."""
    policy.eval()
    batch = synthetic_batch(policy.config, 1, with_action=False)
    with torch.no_grad():
        counter = FlopCounterMode(display=False, custom_mapping=EXTRA_FLOP_FORMULAS)
        with counter:
            policy.predict_action_chunk(batch)
        policy.predict_action_chunk(batch)  # warm-up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            policy.predict_action_chunk(batch)
            times.append(time.perf_counter() - start)
    return {
        "params_m": sum(p.numel() for p in policy.parameters()) / 1e6,
        "gflops": counter.get_total_flops() / 1e9,
        "latency_ms": 1e3 * statistics.median(times),
    }


def train_step_time(policy: PreTrainedPolicy, batch_size: int, repeats: int = 3) -> float:
    """Median seconds of forward + backward + optimiser step at `batch_size` (after one warm-up)."""
    return train_step_times(policy, batch_size, repeats=repeats)["fp32"]


AUTOCAST_DTYPES = {"fp32": None, "bf16": torch.bfloat16}
# A variant of the training step: a precision, optionally with "+fused" (torch's fused AdamW kernel, the
# optimiser preset of focal_cvae and act_trainable_norm: `lerobot_focal.policy.optim`).
FUSED = "+fused"


def train_step_times(
    policy: PreTrainedPolicy, batch_size: int, *, dtypes: tuple[str, ...] = ("fp32",), repeats: int = 3
) -> dict[str, float]:
    """Median seconds of a training step per variant, the variants interleaved step by step.

    A variant is "fp32" (no autocast) or "bf16" (`torch.autocast("cpu", dtype=torch.bfloat16)`, what
    `lerobot-train --policy.use_amp=true` runs on the CPU through Accelerate), each optionally with
    "+fused" for torch's fused AdamW instead of the per-parameter loop. Interleaving puts every variant
    under the same machine load.
    """
    unknown = [d for d in dtypes if d.removesuffix(FUSED) not in AUTOCAST_DTYPES]
    if unknown:
        valid = [*AUTOCAST_DTYPES, *(d + FUSED for d in AUTOCAST_DTYPES)]
        raise ValueError(f"dtypes must be among {valid}. Got {unknown}.")
    policy.train()
    batch = synthetic_batch(policy.config, batch_size, with_action=True)
    optimizers = {
        d: torch.optim.AdamW(policy.get_optim_params(), lr=1e-5, fused=d.endswith(FUSED)) for d in dtypes
    }
    times: dict[str, list[float]] = {d: [] for d in dtypes}
    for i in range(repeats + 1):
        for dtype in dtypes:
            low = AUTOCAST_DTYPES[dtype.removesuffix(FUSED)]
            optimizer = optimizers[dtype]
            start = time.perf_counter()
            with torch.autocast("cpu", dtype=low or torch.bfloat16, enabled=low is not None):
                loss, _ = policy.forward(batch)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if i:  # the first round warms up every variant
                times[dtype].append(time.perf_counter() - start)
    policy.eval()
    return {d: statistics.median(t) for d, t in times.items()}
