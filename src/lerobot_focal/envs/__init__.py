"""The `aloha_rgbd` env plugin: gym-aloha's bimanual tasks with RGB-D cameras and perception-deficiency scenes.

Importing this package only chooses the OpenGL backend: on a Linux machine with no display and no
`MUJOCO_GL` set, MuJoCo and dm_control would try GLFW (which needs X11) and fail, so `MUJOCO_GL=egl` is
set before any submodule imports MuJoCo. An explicit `MUJOCO_GL` is always respected.
"""

import os
import sys


def use_egl_when_headless() -> None:
    """Set `MUJOCO_GL=egl` on a display-less Linux machine when the user chose no backend."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and not has_display:
        os.environ.setdefault("MUJOCO_GL", "egl")
        # PyOpenGL must agree with MuJoCo's context, otherwise its GL calls go to a missing X display.
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


use_egl_when_headless()
