"""Shared helpers of the env tests: tiny images, real MuJoCo rendering on the CPU (EGL)."""

import pytest

from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv

HEIGHT, WIDTH = 60, 80


def make_env(**overrides) -> AlohaRGBDEnv:
    kwargs = {"height": HEIGHT, "width": WIDTH, "episode_length": 30}
    kwargs.update(overrides)
    return AlohaRGBDEnv(**kwargs)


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
