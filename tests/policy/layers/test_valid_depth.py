"""`ValidDepthNorm`: depth standardised with the cumulative statistics of valid pixels, holes marked."""

import numpy as np
import pytest
import torch

from lerobot_focal.policy.layers.valid_depth import ValidDepthNorm

HW = (15, 20)


def _depth(seed: int, *, hole_share: float = 0.5, batch: int = 2) -> torch.Tensor:
    """(B, 1, H, W) depth in mm around 700, `hole_share` of the pixels 0."""
    gen = torch.Generator().manual_seed(seed)
    depth = 700 + 130 * torch.randn(batch, 1, *HW, generator=gen, dtype=torch.float64)
    holes = torch.rand(batch, 1, *HW, generator=gen) < hole_share
    return torch.where(holes, 0.0, depth.clamp_min(20)).float()


def test_statistics_are_the_cumulative_ones_of_every_valid_pixel_seen():
    norm = ValidDepthNorm().train()
    first, second = _depth(0), _depth(1, hole_share=0.3, batch=3)  # batches of other sizes and hole shares
    norm(first)
    norm(second)
    seen = np.concatenate([d.numpy().ravel() for d in (first, second)]).astype(np.float64)
    valid = seen[seen > 0]
    assert int(norm.count) == valid.size
    np.testing.assert_allclose(float(norm.mean), valid.mean(), rtol=1e-12)
    np.testing.assert_allclose(float(norm.std), valid.std(), rtol=1e-9)
    # Not the last batch's statistics, nor those with holes counted.
    last = second.double().numpy()[second.numpy() > 0]
    assert abs(float(norm.mean) - last.mean()) > 1e-3
    assert abs(float(norm.mean) - seen.mean()) > 100


def test_output_is_the_standardised_depth_and_the_mask_with_holes_at_zero():
    norm = ValidDepthNorm().train()
    depth = _depth(0)
    out = norm(depth)
    assert out.shape == (2, 2, *HW) and out.dtype == depth.dtype
    valid = depth > 0
    assert torch.equal(out[:, 1:], valid.float())
    assert torch.all(out[:, :1][~valid] == 0)
    values = depth[valid].double().numpy()
    expected = (values - values.mean()) / np.sqrt(values.var() + norm.eps)
    np.testing.assert_allclose(out[:, :1][valid].numpy(), expected, rtol=1e-5, atol=1e-5)


def test_the_first_training_batch_gives_finite_output_even_all_holes():
    out = ValidDepthNorm().train()(torch.zeros(2, 1, *HW))
    assert torch.equal(out, torch.zeros_like(out))
    one_reading = torch.zeros(2, 1, *HW)
    one_reading[0, 0, 3, 4] = 850.0  # a single valid pixel: std 0
    out = ValidDepthNorm().train()(one_reading)
    assert torch.isfinite(out).all() and out[0, 0, 3, 4] == 0 and out[0, 1, 3, 4] == 1


def test_eval_mode_uses_the_statistics_without_updating_them():
    norm = ValidDepthNorm().train()
    norm(_depth(0))
    before = {k: v.clone() for k, v in norm.state_dict().items()}
    norm.eval()
    other = _depth(5) * 2
    out = norm(other)
    for key, value in norm.state_dict().items():
        assert torch.equal(value, before[key]), key
    valid = other > 0
    expected = (other[valid].double() - norm.mean) / (norm.var + norm.eps).sqrt()
    torch.testing.assert_close(out[:, :1][valid], expected.float())


def test_eval_before_any_training_batch_says_so():
    with pytest.raises(RuntimeError, match="no depth statistics.*Train the policy"):
        ValidDepthNorm().eval()(_depth(0))
    with pytest.raises(ValueError, match=r"expects \(B, 1, H, W\) depth. Got \(2, 2, 15, 20\)"):
        ValidDepthNorm()(torch.zeros(2, 2, *HW))


def test_the_statistics_round_trip_through_the_state_dict():
    norm = ValidDepthNorm().train()
    norm(_depth(0))
    state = norm.state_dict()
    assert set(state) == {"count", "total", "total_sq"}
    assert all(v.dtype == torch.float64 for v in state.values())
    loaded = ValidDepthNorm()
    loaded.load_state_dict(state)
    depth = _depth(3)
    assert torch.equal(loaded.eval()(depth), norm.eval()(depth))
