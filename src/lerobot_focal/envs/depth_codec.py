"""Depth as an 8-bit, 3-channel image: how the "ACT + depth" baseline feeds depth to ACT's RGB ResNet.

LeRobot's ACT only reads 3-channel images. The paper's "baseline + depth" gives ACT the depth map as a
second camera; we encode it linearly over the ALOHA workspace range (the top camera sees the table at
about 0.8 m, the arms nearer) and repeat it over three channels. The dataset view and the env use this
one function, so training and evaluation see identical values. Invalid pixels (no measurement) become 0:
readings at or below 10 mm, because LeRobot's depth-video quantiser stores a sensor's 0 as its depth_min
of 0.01 m.
"""

import numpy as np

from lerobot_focal.constants import MIN_VALID_DEPTH_MM

DEPTH_RGB_NEAR_MM = 300.0
DEPTH_RGB_FAR_MM = 1500.0


def depth_to_rgb8(
    depth_mm: np.ndarray,
    *,
    near_mm: float = DEPTH_RGB_NEAR_MM,
    far_mm: float = DEPTH_RGB_FAR_MM,
    min_valid_mm: float = MIN_VALID_DEPTH_MM,
) -> np.ndarray:
    """(..., H, W, 1) depth in mm (0 = no measurement) -> (..., H, W, 3) uint8, 0 where invalid.

    Near maps to 1 and far to 255, so that 0 stays reserved for "no measurement".
    """
    if depth_mm.shape[-1] != 1:
        raise ValueError(f"`depth_mm` must be channel-last with 1 channel. Got shape {depth_mm.shape}.")
    if not 0 <= near_mm < far_mm:
        raise ValueError(f"Need 0 <= near_mm < far_mm. Got near_mm={near_mm!r}, far_mm={far_mm!r}.")
    depth = depth_mm.astype(np.float32)
    valid = np.isfinite(depth) & (depth > min_valid_mm)
    scaled = 1 + np.clip((depth - near_mm) / (far_mm - near_mm), 0, 1) * 254
    code = np.where(valid, np.rint(scaled), 0).astype(np.uint8)
    return np.repeat(code, 3, axis=-1)
