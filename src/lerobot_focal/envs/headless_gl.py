"""Importing this module chooses MuJoCo's OpenGL backend on a headless machine; import it before MuJoCo.

MuJoCo and dm_control pick their GL backend from `MUJOCO_GL` when they are imported. On a Linux machine
with no display and no `MUJOCO_GL` set they would try GLFW (which needs X11) and fail, so importing this
module sets `MUJOCO_GL=egl` (and `PYOPENGL_PLATFORM` to match) in that case only; an explicit choice is
always respected. The package itself never imports it: the modules that load MuJoCo do (the env, its
renderer and scenes, the demos), so only processes that simulate get the variables.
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
