"""FLOP counting of the cost table: grid_sample, which torch's counter skips, is counted by our formula."""

import torch
import torch.nn.functional as F  # noqa: N812 (torch's convention)
from torch.utils.flop_counter import FlopCounterMode

from lerobot_focal.bench.efficiency import EXTRA_FLOP_FORMULAS, inference_cost, synthetic_batch
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import make_config


def _flops(fn, mapping=None) -> int:
    counter = FlopCounterMode(display=False, custom_mapping=mapping)
    with counter, torch.no_grad():
        fn()
    return counter.get_total_flops()


def test_grid_sample_is_counted_per_point_and_channel():
    features, grid = torch.randn(2, 8, 5, 6), torch.rand(2, 3, 4, 2) * 2 - 1
    sample = lambda: F.grid_sample(features, grid, align_corners=False)  # noqa: E731
    assert _flops(sample) == 0  # torch's counter alone misses it
    assert _flops(sample, EXTRA_FLOP_FORMULAS) == 2 * 3 * 4 * (7 * 8 + 10)


def test_focal_cvae_cost_includes_its_sampling():
    torch.manual_seed(0)
    policy = FocalCVAEPolicy(make_config()).eval()
    batch = synthetic_batch(policy.config, 1, with_action=False)
    without = _flops(lambda: policy.predict_action_chunk(batch))
    with_sampling = _flops(lambda: policy.predict_action_chunk(batch), EXTRA_FLOP_FORMULAS)
    assert with_sampling > without > 0
    assert inference_cost(policy, repeats=1)["gflops"] * 1e9 == with_sampling
