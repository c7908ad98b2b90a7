"""What a scene does to the image, measured: colour contrast between the objects and the table, mean
luminance, and the share of depth pixels without a measurement. The scene tests and
`studies/scene_severity.py` (the severity table of docs/env.md) both measure with these.
"""

import mujoco
import numpy as np

from lerobot_focal.envs.scenes import OBJECT_GEOMS, TABLE_GEOM


def segmentation(env, camera: str) -> np.ndarray:
    """Geom id seen at each pixel of `camera` of an `AlohaRGBDEnv` (H, W), -1 where no geom, from
    MuJoCo's own renderer."""
    with mujoco.Renderer(env.model, env.height, env.width) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(env.data, camera)
        seg = renderer.render()
    return np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)


def object_and_table_masks(env, camera: str) -> tuple[np.ndarray, np.ndarray]:
    """(objects, table): boolean (H, W) masks of the task's manipulated objects and of the table."""
    seg = segmentation(env, camera)
    objects = np.isin(seg, [env.model.geom(name).id for name in OBJECT_GEOMS[env.task]])
    return objects, seg == env.model.geom(TABLE_GEOM).id


def rgb_contrast(image: np.ndarray, objects: np.ndarray, table: np.ndarray) -> float:
    """Mean over the colour channels of |mean object colour - mean table colour|, in 0-255 units."""
    image = image.astype(np.float64)
    return float(np.abs(image[objects].mean(0) - image[table].mean(0)).mean())


def mean_luminance(image: np.ndarray) -> float:
    """Rec. 601 luma of the whole image, averaged, in 0-255 units."""
    return float((image.astype(np.float64) @ np.array([0.299, 0.587, 0.114])).mean())


def invalid_depth_share(depth: np.ndarray) -> float:
    """Share of depth pixels reading 0 (no measurement)."""
    return float(np.mean(np.asarray(depth) == 0))
