"""Pinhole intrinsics of the env's cameras at the rendered size, so that a depth frame can be unprojected
to a point cloud (a depth-to-point-cloud policy, LeRobot's LIBERO depth PR's `observation["intrinsics"]`).

MuJoCo cameras are ideal pinholes with square pixels and the principal point at the image centre: the
vertical field of view `fovy` (degrees) fixes f = (H / 2) / tan(fovy / 2) pixels. Pixel (u, v) counts
columns and rows from the top-left pixel's centre, so the centre lies at ((W - 1) / 2, (H - 1) / 2). With
the env's depth z (along the optical axis), the point in the OpenCV camera frame (x right, y down, z
forward) is ((u - cx) z / fx, (v - cy) z / fy, z); MuJoCo's camera frame is (x, -y, -z) of that.
"""

import math

import mujoco
import numpy as np

# The file a recording's intrinsics are written to, beside LeRobot's info.json.
INTRINSICS_FILE = "camera_intrinsics.json"


def camera_intrinsics(model: mujoco.MjModel, camera: str, height: int, width: int) -> np.ndarray:
    """K, float32 (3, 3): [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] of `camera` rendered at height x width."""
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        raise ValueError(f"The model has no camera {camera!r}.")
    f = (height / 2) / math.tan(math.radians(float(model.cam_fovy[cam_id])) / 2)
    return np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]], dtype=np.float32)


def intrinsics_record(intrinsics: dict[str, np.ndarray], height: int, width: int, depth_key) -> dict:
    """A recording's metadata: per depth stream key its fx, fy, cx, cy, size and conventions."""
    return {
        depth_key(cam): {
            "fx": float(k[0, 0]),
            "fy": float(k[1, 1]),
            "cx": float(k[0, 2]),
            "cy": float(k[1, 2]),
            "width": width,
            "height": height,
            "model": "pinhole, no distortion",
            "depth": "millimetres along the optical axis, 0 = no measurement",
            "pixel_origin": "centre of the top-left pixel",
        }
        for cam, k in intrinsics.items()
    }
