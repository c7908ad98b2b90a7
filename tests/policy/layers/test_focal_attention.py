import pytest
import torch
from einops import rearrange

from lerobot_focal.policy.layers.focal_attention import FocalAttention, FocalAttentionOutput, in_map_offsets
from lerobot_focal.policy.layers.grids import reference_points

DIM = 32


def make(**kwargs) -> FocalAttention:
    torch.manual_seed(0)
    return FocalAttention(DIM, heads=4, **kwargs)


def randomise_offsets(attn: FocalAttention) -> None:
    torch.nn.init.normal_(attn.offset_net[-1].weight, std=0.5)


@pytest.mark.parametrize(("height", "width", "grid"), [(15, 20, (8, 10)), (7, 9, (4, 5))])
def test_zero_offsets_sample_exactly_the_reference_grid(height, width, grid):
    attn = make(downsample_factor=2)
    randomise_offsets(attn)
    torch.nn.init.zeros_(attn.offset_net[-1].weight)
    torch.nn.init.zeros_(attn.offset_net[-1].bias)
    res = attn(torch.randn(2, DIM, height, width), return_sampling_points=True)
    assert isinstance(res, FocalAttentionOutput)
    assert res.out.shape == (2, height * width, DIM)
    assert res.reference_points.shape == (*grid, 2)
    assert res.sampling_points.shape == (2, 1, *grid, 2)
    assert torch.equal(res.sampling_points, res.reference_points.expand_as(res.sampling_points))
    assert torch.equal(res.reference_points, reference_points(*grid, device="cpu", dtype=torch.float32))


def test_offsets_are_bounded_and_gradients_reach_the_offset_network():
    attn = make(downsample_factor=2, offset_range_factor=2.0, offset_groups=2)
    randomise_offsets(attn)
    x = torch.randn(2, DIM, 7, 9, requires_grad=True)
    res = attn(x, return_sampling_points=True)
    assert res.sampling_points.shape == (2, 2, 4, 5, 2)
    shift = (res.sampling_points - res.reference_points).abs()
    assert (shift[..., 0] <= 2.0 / 4 + 1e-6).all() and (shift[..., 1] <= 2.0 / 3 + 1e-6).all()
    assert shift.amax() > 0
    res.out.square().mean().backward()
    for param in attn.offset_net.parameters():
        assert param.grad is not None and param.grad.abs().sum() > 0
    assert attn.rpe_table.grad.abs().sum() > 0 and x.grad.abs().sum() > 0


def test_zero_offset_grid_gradient_is_nonzero_at_init():
    # Default init starts on the reference grid; the last conv must still learn from there.
    attn = make()
    attn(torch.randn(1, DIM, 15, 20)).square().mean().backward()
    assert attn.offset_net[-1].weight.grad.abs().sum() > 0


def test_r1_zero_offsets_zero_rpe_equals_standard_multi_head_attention():
    attn = make(downsample_factor=1).double()
    torch.nn.init.zeros_(attn.rpe_table)
    x = torch.randn(2, DIM, 5, 6, dtype=torch.float64)
    out = attn(x)
    tokens = rearrange(x, "b c h w -> b (h w) c")
    q, k, v = (
        rearrange(proj(tokens), "b n (m d) -> b m n d", m=4) for proj in (attn.to_q, attn.to_k, attn.to_v)
    )
    weights = (q @ k.transpose(-1, -2) / (DIM // 4) ** 0.5).softmax(-1)
    expected = attn.to_out(rearrange(weights @ v, "b m n d -> b n (m d)"))
    torch.testing.assert_close(out, expected, atol=1e-9, rtol=0)


def test_rpe_bias_is_the_table_entry_at_the_pixel_displacement():
    # r = 1, zero offsets: query (row 0, col 0) vs key (row 0, col 1) is a shift of -1 column.
    attn = make(downsample_factor=1, rpe_table_size=(3, 4)).double()
    with torch.no_grad():
        attn.rpe_table.zero_()
        attn.rpe_table[:, 2, 3 - 1] = 50.0  # centre row, one column left of centre
        attn.to_k.weight.zero_()
        attn.to_k.bias.zero_()  # no content scores: only the bias decides
    x = torch.randn(1, DIM, 3, 4, dtype=torch.float64)
    out = attn(x)
    v = attn.to_v(rearrange(x, "b c h w -> b (h w) c"))
    # Query 0 puts (almost) all its weight on key 1, its right neighbour.
    torch.testing.assert_close(out[0, 0], attn.to_out(v[0, 1]), atol=1e-6, rtol=0)


def test_cross_modal_grid_follows_the_context_map():
    attn = make(downsample_factor=2)
    randomise_offsets(attn)
    rgb, depth = torch.randn(2, DIM, 15, 20), torch.randn(2, DIM, 8, 10)
    pos_q, pos_k = torch.randn(1, 15 * 20, DIM), torch.randn(2, 8 * 10, DIM)
    res = attn(rgb, context=depth, query_pos=pos_q, key_pos=pos_k, return_sampling_points=True)
    assert res.out.shape == (2, 300, DIM)
    assert res.sampling_points.shape == (2, 1, 4, 5, 2)
    # The keys come from the context: changing it changes the output, the query map size stays.
    other = attn(rgb, context=torch.randn(2, DIM, 8, 10), query_pos=pos_q, key_pos=pos_k)
    assert not torch.allclose(res.out, other)
    assert not torch.allclose(res.out, attn(rgb, context=depth))  # position embeddings are used


def test_eval_is_deterministic():
    attn = make(dropout=0.1).eval()
    x = torch.randn(1, DIM, 7, 9)
    assert torch.equal(attn(x), attn(x))


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="divisible"):
        FocalAttention(30, heads=4)
    with pytest.raises(ValueError, match="offset_groups"):
        FocalAttention(32, heads=4, offset_groups=3)
    with pytest.raises(ValueError, match="downsample_factor"):
        FocalAttention(32, heads=4, downsample_factor=0)
    attn = make()
    with pytest.raises(ValueError, match="`x` must be"):
        attn(torch.randn(1, DIM + 1, 4, 4))
    with pytest.raises(ValueError, match="context"):
        attn(torch.randn(2, DIM, 4, 4), context=torch.randn(1, DIM, 4, 4))
    with pytest.raises(ValueError, match="key_pos"):
        attn(torch.randn(1, DIM, 4, 4), key_pos=torch.randn(1, 15, DIM))


@pytest.mark.parametrize(("height", "width"), [(4, 5), (2, 3), (1, 2), (7, 9)])
def test_sampling_points_never_leave_the_map(height, width):
    # Huge raw offsets saturate tanh in every direction; with DAT's bound alone most points of these
    # small maps would leave [-1, 1] and sample zero padding.
    attn = make(downsample_factor=2, offset_groups=2)
    torch.nn.init.normal_(attn.offset_net[-1].weight, std=50.0)
    torch.nn.init.normal_(attn.offset_net[-1].bias, std=50.0)
    x = torch.randn(3, DIM, height, width, requires_grad=True)
    res = attn(x, return_sampling_points=True)
    assert res.sampling_points.abs().amax() <= 1.0 + 1e-6
    assert (res.sampling_points - res.reference_points).abs().amax() > 0.1  # they did move
    res.out.square().mean().backward()
    assert attn.offset_net[-1].weight.grad.abs().sum() > 0


def test_an_edge_point_can_always_move_inwards():
    reference = torch.tensor([[[1.0, -1.0]]])  # right edge in x, top edge in y
    bound = torch.tensor([0.5, 0.5])
    direction = torch.zeros(1, 1, 2, requires_grad=True)
    offsets = in_map_offsets(direction, reference, bound)
    # At rest (tanh(0) = 0) the slope is the mean of the two rooms: a point on the edge is never stuck.
    offsets.sum().backward()
    torch.testing.assert_close(direction.grad, torch.tensor([[[0.25, 0.25]]]))
    outward = in_map_offsets(torch.tensor([[[1.0, -1.0]]]), reference, bound)
    inward = in_map_offsets(torch.tensor([[[-1.0, 1.0]]]), reference, bound)
    torch.testing.assert_close(outward, torch.zeros(1, 1, 2))
    torch.testing.assert_close(inward, torch.tensor([[[-0.5, 0.5]]]))


@pytest.mark.parametrize(
    ("height", "width", "r", "min_points", "grid"),
    [
        (15, 20, 2, 16, (8, 10)),  # 480 x 640 frames: r = 2 kept
        (4, 5, 2, 16, (4, 5)),  # 120 x 160 frames: 2 x 3 = 6 points is too few, r = 1
        (4, 5, 2, 6, (2, 3)),
        (2, 3, 2, 16, (2, 3)),  # smaller than min_points: the whole map
        (8, 10, 4, 16, (4, 5)),  # r = 4 gives 2 x 3; r = 3 gives 3 x 4 = 12; r = 2 gives 4 x 5
    ],
)
def test_grid_keeps_a_minimum_of_points(height, width, r, min_points, grid):
    attn = make(downsample_factor=r, min_points=min_points)
    assert attn.grid_size(height, width) == grid
