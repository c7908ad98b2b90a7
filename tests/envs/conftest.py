"""Shared helpers of the env tests: tiny images, real MuJoCo rendering on the CPU (EGL)."""

import mujoco
import numpy as np
import pytest

from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv

HEIGHT, WIDTH = 60, 80


def make_env(**overrides) -> AlohaRGBDEnv:
    kwargs = {"height": HEIGHT, "width": WIDTH, "episode_length": 30}
    kwargs.update(overrides)
    return AlohaRGBDEnv(**kwargs)


def segmentation(env: AlohaRGBDEnv, camera: str) -> np.ndarray:
    """Geom id seen at each pixel of `camera` (H, W), -1 where no geom, from MuJoCo's own renderer."""
    with mujoco.Renderer(env.model, env.height, env.width) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(env.data, camera)
        seg = renderer.render()
    return np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)


@pytest.fixture
def env_factory():
    envs = []

    def factory(**overrides) -> AlohaRGBDEnv:
        env = make_env(**overrides)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()
