"""The GL backend is chosen where MuJoCo is loaded, never by importing the plugin."""

import os
import subprocess
import sys

import pytest

PROBE = """
import os
import lerobot_policy_focal_cvae  # what LeRobot imports for every command
assert "MUJOCO_GL" not in os.environ and "PYOPENGL_PLATFORM" not in os.environ, "set by the plugin import"
import lerobot_focal.envs.aloha_rgbd_env  # loads MuJoCo
print(os.environ.get("MUJOCO_GL"), os.environ.get("PYOPENGL_PLATFORM"))
"""


def _headless_env(**extra: str) -> dict[str, str]:
    drop = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, **extra}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="EGL is chosen on headless Linux only")
def test_plugin_import_leaves_the_gl_variables_and_the_env_module_sets_egl():
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=_headless_env(), capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["egl", "egl"]


def test_an_explicit_backend_is_respected():
    probe = "import os, lerobot_focal.envs.headless_gl; print(os.environ['MUJOCO_GL'])"
    out = subprocess.run(
        [sys.executable, "-c", probe],
        env=_headless_env(MUJOCO_GL="osmesa"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "osmesa"
