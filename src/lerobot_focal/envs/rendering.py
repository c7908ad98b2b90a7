"""Colour and depth from one MuJoCo render pass, and depth in a real sensor's encoding.

`mujoco.Renderer.render()` reads either colour or depth, so RGB-D through its public API costs two
full passes (the colour pass, with its shadow pass, costs the most).
`RGBDRenderer` draws the scene once and reads both buffers from it, which also guarantees that colour
and depth show the same instant.

Depth is the distance along the camera's optical axis (z-depth, as RealSense-type sensors report it),
recovered from MuJoCo's reversed-Z depth buffer with the same projection constants `mujoco.Renderer`
uses. `depth_to_millimetres` turns it into LeRobot's depth-camera convention: uint16 millimetres
(H, W, 1), 0 where nothing is hit within the sensor's working range.

Axis legend: H - image height, W - image width.
"""

import lerobot_focal.envs.headless_gl  # noqa: F401  (EGL on a headless machine, before MuJoCo loads)

# isort: split
import atexit
import weakref

import mujoco
import numpy as np

MM_PER_M = 1000.0
UINT16_MAX = np.iinfo(np.uint16).max
# gym-aloha's scene.xml sets 4096 / 4x for its 480x640 views; these bounds keep that at full size.
MIN_SHADOW_MAP, MAX_SHADOW_MAP = 512, 4096
SHADOW_TEXELS_PER_PIXEL = 4
# Multisampling makes software rendering much slower at small sizes, so it only starts where
# gym-aloha's own images start (480 px) and aliasing shows most on thin robot links.
MULTISAMPLING_FROM_PX, DEFAULT_MULTISAMPLING = 480, 4


def default_shadow_map_size(height: int, width: int) -> int:
    """Next power of two of 4 x the longer image side, within [512, 4096] (1024 at 120x160)."""
    wanted = SHADOW_TEXELS_PER_PIXEL * max(height, width)
    return int(np.clip(1 << int(np.ceil(np.log2(wanted))), MIN_SHADOW_MAP, MAX_SHADOW_MAP))


def default_multisampling(height: int, width: int) -> int:
    """0 below 480 px on the longer side, gym-aloha's 4 from there."""
    return DEFAULT_MULTISAMPLING if max(height, width) >= MULTISAMPLING_FROM_PX else 0


class RGBDRenderer(mujoco.Renderer):
    """A `mujoco.Renderer` that returns colour and metric depth of one camera from a single pass.

    The model's `vis.global_.offwidth/offheight` must be at least the image size and its
    `vis.quality` holds the shadow-map size and multisampling (see `scenes.build_model`). Build it
    lazily in the process that renders: the GL context cannot cross a fork.
    """

    def __init__(self, model: mujoco.MjModel, height: int, width: int, *, fog: bool = False) -> None:
        super().__init__(model, height=height, width=width)
        # MuJoCo's EGL module terminates the display at exit; free this context before that (atexit runs
        # newest first), instead of in __del__ at interpreter teardown, which fails noisily.
        atexit.register(_close_if_alive, weakref.ref(self))
        self._scene.flags[mujoco.mjtRndFlag.mjRND_FOG] = fog
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._zbuffer = np.empty((height, width), dtype=np.float32)
        self._cameras: dict[str, mujoco.MjvCamera] = {}
        # Constants of MuJoCo's reversed-Z projection (as in mujoco.Renderer.render) in float32, like
        # glFrustum, then float64 for the division.
        extent = model.stat.extent
        near = np.float32(model.vis.map.znear * extent)
        far = np.float32(model.vis.map.zfar * extent)
        c_coef = -(far + near) / (far - near)
        d_coef = -(np.float32(2) * far * near) / (far - near)
        self._c_coef = float(np.float32(-0.5) * c_coef - np.float32(0.5))
        self._d_coef = float(np.float32(-0.5) * d_coef)
        self.far_m = float(far)

    def _camera(self, name: str) -> mujoco.MjvCamera:
        if name not in self._cameras:
            cam_id = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if cam_id < 0:
                names = [self._model.camera(i).name for i in range(self._model.ncam)]
                raise ValueError(f"Camera {name!r} is not in the model. Valid choices: {names}.")
            camera = mujoco.MjvCamera()
            camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            camera.fixedcamid = cam_id
            self._cameras[name] = camera
        return self._cameras[name]

    def render_rgbd(self, data: mujoco.MjData, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """Render `camera` once and read both buffers.

        Returns:
            rgb: uint8 (H, W, 3).
            depth: float32 (H, W) metres along the optical axis; `far_m` where nothing was hit.
        """
        self.update_scene(data, self._camera(camera))
        if self._gl_context:
            self._gl_context.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._mjr_context)
        mujoco.mjr_readPixels(self._rgb, self._zbuffer, self._rect, self._mjr_context)
        # OpenGL's rows run bottom-up.
        rgb = np.flipud(self._rgb).copy()
        depth = (self._d_coef / (np.flipud(self._zbuffer).astype(np.float64) + self._c_coef)).astype(
            np.float32
        )
        return rgb, depth


def _close_if_alive(ref: weakref.ref) -> None:
    renderer = ref()
    if renderer is not None:
        renderer.close()


def mask_depth_range(depth_m: np.ndarray, *, min_m: float, max_m: float) -> np.ndarray:
    """(H, W) metres with 0 wherever the value is non-finite or outside [min_m, max_m] (e.g. the far plane)."""
    valid = np.isfinite(depth_m) & (depth_m >= min_m) & (depth_m <= max_m)
    return np.where(valid, depth_m, 0.0).astype(np.float32)


def depth_to_millimetres(depth_m: np.ndarray, *, min_m: float, max_m: float) -> np.ndarray:
    """Encode metric depth like a real depth camera.

    Args:
        depth_m: (H, W) metres; 0 or non-finite = already invalid.
        min_m, max_m: working range; anything outside reads 0.

    Returns:
        uint16 (H, W, 1) millimetres, 0 = no measurement.
    """
    mm = np.rint(mask_depth_range(depth_m, min_m=min_m, max_m=max_m) * MM_PER_M)
    return np.clip(mm, 0, UINT16_MAX).astype(np.uint16)[..., None]
