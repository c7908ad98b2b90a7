import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from lerobot_focal.policy.layers.grids import displacement_to_table_coords, offset_scale, reference_points


@pytest.mark.parametrize(("height", "width"), [(15, 20), (7, 9), (20, 15), (1, 6)])
def test_reference_points_are_pixel_centres_in_xy_order(height, width):
    grid = reference_points(height, width, device="cpu", dtype=torch.float64)
    assert grid.shape == (height, width, 2) and not grid.requires_grad
    # x varies along the width (last axis), y along the height.
    assert torch.equal(grid[0, :, 1], grid[0, :1, 1].expand(width))
    assert torch.equal(grid[:, 0, 0], grid[:1, 0, 0].expand(height))
    if width > 1:
        assert grid[0, 0, 0] == -1 and grid[0, -1, 0] == 1
    if height > 1:
        assert grid[0, 0, 1] == -1 and grid[-1, 0, 1] == 1
    # Sampling a map of that size at its grid reproduces it (align_corners=True).
    feature = torch.randn(2, 3, height, width, dtype=torch.float64)
    sampled = F.grid_sample(feature, grid.expand(2, -1, -1, -1), align_corners=True)
    torch.testing.assert_close(sampled, feature)


def test_reference_points_pick_the_right_pixel_on_a_non_square_map():
    feature = torch.arange(15 * 20, dtype=torch.float32).reshape(1, 1, 15, 20)
    grid = reference_points(15, 20, device="cpu", dtype=torch.float32)
    point = grid[3, 17].reshape(1, 1, 1, 2)  # row 3, column 17
    value = F.grid_sample(feature, point, align_corners=True)
    torch.testing.assert_close(value.flatten(), torch.tensor([3 * 20 + 17.0]))


def test_offset_scale_uses_width_for_x_and_height_for_y():
    torch.testing.assert_close(
        offset_scale(8, 10, device="cpu", dtype=torch.float32), torch.tensor([1 / 9, 1 / 7])
    )
    torch.testing.assert_close(offset_scale(1, 1, device="cpu", dtype=torch.float32), torch.ones(2))
    with pytest.raises(ValueError, match="grid_height"):
        offset_scale(0, 3, device="cpu", dtype=torch.float32)


def test_displacement_of_one_pixel_hits_the_neighbouring_table_entry():
    table = torch.arange(5 * 7, dtype=torch.float64).reshape(1, 1, 5, 7)  # a (2*3-1) x (2*4-1) table
    grid = reference_points(3, 4, device="cpu", dtype=torch.float64)
    disp = grid[1, 2] - grid[0, 1]  # +1 column, +1 row on the 3 x 4 map
    value = F.grid_sample(table, displacement_to_table_coords(disp).reshape(1, 1, 1, 2), align_corners=True)
    centre_row, centre_col = 2, 3
    assert value.item() == pytest.approx((centre_row + 1) * 7 + centre_col + 1)


def test_bad_sizes_raise():
    with pytest.raises(ValueError, match="height"):
        reference_points(0, 4, device="cpu", dtype=torch.float32)
