"""The env's camera intrinsics unproject its depth onto the scene the MuJoCo model describes."""

import mujoco
import numpy as np
import pytest

from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv
from lerobot_focal.envs.intrinsics import camera_intrinsics


def _table_top_z(model, data) -> float:
    """World height of the table geom's top face, from its bounding box and pose in the model."""
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    centre, half = model.geom_aabb[gid][:3], model.geom_aabb[gid][3:]
    rotation = data.geom_xmat[gid].reshape(3, 3)
    return float(data.geom_xpos[gid][2] + (rotation @ centre)[2] + (np.abs(rotation) @ half)[2])


@pytest.mark.parametrize(("height", "width"), [(120, 160), (48, 64)])
def test_unprojected_depth_finds_the_table_plane_at_the_models_height(height, width):
    env = AlohaRGBDEnv("AlohaTransferCube-v0", cameras=("top",), height=height, width=width)
    obs, _ = env.reset(seed=0)
    k = obs["intrinsics"]["top"]
    assert k.dtype == np.float32 and k.shape == (3, 3)
    assert env.observation_space["intrinsics"]["top"].contains(k)
    np.testing.assert_allclose(k, camera_intrinsics(env.model, "top", height, width))
    assert (k[0, 2], k[1, 2]) == ((width - 1) / 2, (height - 1) / 2) and k[0, 0] == k[1, 1]
    z = obs["top_depth"][..., 0].astype(np.float64) / 1000  # mm -> m, along the optical axis
    v, u = np.mgrid[0:height, 0:width]
    camera_frame = np.stack([(u - k[0, 2]) * z / k[0, 0], -(v - k[1, 2]) * z / k[1, 1], -z], -1)  # MuJoCo's
    cid = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, "top")
    world = camera_frame @ env.data.cam_xmat[cid].reshape(3, 3).T + env.data.cam_xpos[cid]
    heights = world[..., 2][z > 0]
    top = _table_top_z(env.model, env.data)
    on_table = np.abs(heights - top) < 0.01
    # Most of what the top camera sees is the table, and it lies on one plane at the model's height.
    assert on_table.mean() > 0.5
    assert np.median(np.abs(heights[on_table] - top)) < 0.002
    # A wrong focal length would tilt and bend that plane: the same check fails with f x 1.2.
    scaled = camera_frame.copy()
    scaled[..., :2] /= 1.2
    wrong = (scaled @ env.data.cam_xmat[cid].reshape(3, 3).T + env.data.cam_xpos[cid])[..., 2][z > 0]
    assert np.abs(wrong - top).max() > 0.01 or (np.abs(wrong - top) < 0.01).mean() < on_table.mean()
    env.close()
