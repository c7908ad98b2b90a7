"""Normalised 2-D grids for ``F.grid_sample`` and the bounds of focal-attention offsets.

Convention used everywhere in the focal attention: coordinates are in ``(x, y)`` order (what
``grid_sample`` expects), ``x`` spans the width and ``y`` the height, normalised to [-1, 1] with
``align_corners=True``, so -1 and +1 are the centres of the first and last pixel of the sampled map.
Height and width are normalised separately (x by W - 1, y by H - 1), which is what keeps non-square
maps such as ResNet's 15 x 20 maps of 480 x 640 frames right.

Axis legend: h - grid height, w - grid width, xy - the (x, y) coordinate pair.
"""

import torch
from torch import Tensor


def _axis(n: int, *, device: torch.device | str | None, dtype: torch.dtype) -> Tensor:
    """n evenly spaced points from -1 to 1; a single point sits at the centre (0)."""
    if n == 1:
        return torch.zeros(1, device=device, dtype=dtype)
    return torch.linspace(-1.0, 1.0, n, device=device, dtype=dtype)


@torch.no_grad()
def reference_points(
    height: int, width: int, *, device: torch.device | str | None, dtype: torch.dtype
) -> Tensor:
    """A uniform ``height x width`` grid of normalised (x, y) points spanning the whole map.

    With ``align_corners=True`` the points of a ``height x width`` grid are exactly the pixel centres of a
    ``height x width`` map; a coarser grid spreads its points evenly from the first to the last pixel
    centre. Built without grad on the caller's device and dtype.

    Args:
        height: number of rows (y uses it).
        width: number of columns (x uses it).
        device: device of the result.
        dtype: floating dtype of the result.

    Returns:
        (height, width, 2) tensor; ``[..., 0]`` is x in [-1, 1] along the width, ``[..., 1]`` is y.
    """
    if height < 1 or width < 1:
        raise ValueError(f"`height` and `width` must be >= 1. Got height={height!r}, width={width!r}.")
    ys = _axis(height, device=device, dtype=dtype)
    xs = _axis(width, device=device, dtype=dtype)
    grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack((grid_x, grid_y), dim=-1)


@torch.no_grad()
def offset_scale(
    grid_height: int, grid_width: int, *, device: torch.device | str | None, dtype: torch.dtype
) -> Tensor:
    """Half the spacing of a reference grid in normalised units, (x, y) order: the unit of offsets.

    Focal attention bounds its offsets as ``tanh(raw) * offset_range_factor * offset_scale``, so an
    ``offset_range_factor`` of 2 lets a point move by at most one reference-grid spacing along each axis
    (DAT's convention). x uses the grid width, y the grid height; a one-point axis uses spacing 2 (the
    whole map).

    Args:
        grid_height: Hg, rows of the reference grid.
        grid_width: Wg, columns of the reference grid.
        device: device of the result.
        dtype: floating dtype of the result.

    Returns:
        (2,) tensor ``[1 / (Wg - 1), 1 / (Hg - 1)]`` (1 for a one-point axis).
    """
    if grid_height < 1 or grid_width < 1:
        raise ValueError(
            f"`grid_height` and `grid_width` must be >= 1. Got {grid_height!r} x {grid_width!r}."
        )
    return torch.tensor(
        [1.0 / max(grid_width - 1, 1), 1.0 / max(grid_height - 1, 1)], device=device, dtype=dtype
    )


def displacement_to_table_coords(displacement: Tensor) -> Tensor:
    """Map a normalised displacement in [-2, 2] to the [-1, 1] coordinates of a relative-position table.

    A displacement between two points of a map (both normalised as in :func:`reference_points`) lies in
    [-2, 2]. A relative-position table of size ``2T - 1`` along an axis, sampled with
    ``align_corners=True``, has its centre entry (index T - 1) at 0, so halving the displacement maps a
    shift of ``s`` pixels on a T-pixel map to table index ``T - 1 + s``.

    Args:
        displacement: (..., 2) normalised (x, y) displacements.

    Returns:
        (..., 2) table coordinates for ``grid_sample``.
    """
    return displacement * 0.5
