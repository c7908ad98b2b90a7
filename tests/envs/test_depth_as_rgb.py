"""`depth_as_rgb`: the env hands depth to 3-channel (ACT) policies exactly as the dataset view encodes it."""

import numpy as np
import pytest
import torch
from lerobot.envs.utils import preprocess_observation

from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig
from lerobot_focal.envs.depth_codec import DEPTH_RGB_FAR_MM, DEPTH_RGB_NEAR_MM, depth_to_rgb8
from tests.envs.conftest import HEIGHT, WIDTH


def test_codec_maps_the_range_linearly_and_keeps_zero_for_invalid():
    depth = np.array([[0.0], [5.0], [DEPTH_RGB_NEAR_MM], [900.0], [DEPTH_RGB_FAR_MM], [9000.0], [np.nan]])
    code = depth_to_rgb8(depth[:, None, :])[:, 0]  # (7, 3)
    assert code.dtype == np.uint8 and code.shape == (7, 3)
    assert (code[:, 0] == code[:, 1]).all() and (code[:, 1] == code[:, 2]).all()
    assert code[:, 0].tolist() == [0, 0, 1, 128, 255, 255, 0]
    with pytest.raises(ValueError, match="1 channel"):
        depth_to_rgb8(np.zeros((2, 2, 3)))


def test_env_preprocessor_encodes_rendered_depth_as_rgb(env_factory):
    cfg = AlohaRGBDEnvConfig(observation_height=HEIGHT, observation_width=WIDTH, depth_as_rgb=True)
    assert cfg.features["top_depth"].shape == (HEIGHT, WIDTH, 3)
    env = env_factory()
    obs, _ = env.reset(seed=3)
    batched = {
        k: (v[None] if isinstance(v, np.ndarray) else {c: i[None] for c, i in v.items()})
        for k, v in obs.items()
    }
    pre, _ = cfg.get_env_processors()
    out = pre(preprocess_observation(batched))
    depth_rgb = out["observation.images.top_depth"]
    assert depth_rgb.shape == (1, 3, HEIGHT, WIDTH)
    expected = torch.from_numpy(depth_to_rgb8(obs["top_depth"])).permute(2, 0, 1)[None] / 255.0
    assert torch.equal(depth_rgb, expected)
    seen = depth_rgb[depth_rgb > 0]  # pixels where the camera hits something within range
    assert seen.numel() > 0.3 * depth_rgb.numel()
    assert 0.2 < float(seen.mean()) < 0.8  # the table lies inside the encoded range
