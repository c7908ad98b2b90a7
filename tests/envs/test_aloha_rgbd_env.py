"""AlohaRGBDEnv: observation layout, depth correctness, poses, phases, rendering switches."""

import mujoco
import numpy as np
import pytest
from gym_aloha.utils import sample_box_pose

from lerobot_focal.envs.configuration_aloha_rgbd import CAMERAS
from lerobot_focal.envs.phases import INSERTION, SUCCESS_REWARD, TRANSFER_CUBE
from tests.envs.conftest import HEIGHT, WIDTH


@pytest.mark.parametrize("task", [TRANSFER_CUBE, INSERTION])
def test_observation_keys_dtypes_and_shapes(env_factory, task):
    env = env_factory(task=task, cameras=("top", "left_wrist"))
    obs, info = env.reset(seed=1)
    assert set(obs) == {"pixels", "top_depth", "left_wrist_depth", "intrinsics", "agent_pos", "velocity"}
    assert set(obs["intrinsics"]) == {"top", "left_wrist"}
    assert set(obs["pixels"]) == {"top", "left_wrist"}
    for cam in ("top", "left_wrist"):
        assert obs["pixels"][cam].shape == (HEIGHT, WIDTH, 3) and obs["pixels"][cam].dtype == np.uint8
        assert obs[f"{cam}_depth"].shape == (HEIGHT, WIDTH, 1) and obs[f"{cam}_depth"].dtype == np.uint16
    assert obs["agent_pos"].shape == (14,) and obs["agent_pos"].dtype == np.float32
    assert obs["velocity"].shape == (14,) and obs["velocity"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert info == {"is_success": False, "max_reward": 0, "phase": 0}

    obs, reward, terminated, truncated, info = env.step(obs["agent_pos"])
    assert env.observation_space.contains(obs)
    assert reward == 0 and not terminated and not truncated and info["is_success"] is False
    assert env.render().shape == (HEIGHT, WIDTH, 3)


def test_model_cameras_match_the_config_constant(env_factory):
    env = env_factory()
    assert {env.model.camera(i).name for i in range(env.model.ncam)} == set(CAMERAS)


def test_depth_of_bare_table_pixels_equals_the_ray_distance(env_factory):
    """Rendered z-depth vs. MuJoCo's ray cast through the pixel centre, for every pixel on the table."""
    env = env_factory(height=48, width=64)
    obs, _ = env.reset(seed=0)
    depth_m = obs["top_depth"][..., 0] / 1000.0
    model, data = env.model, env.data
    cam = model.camera("top").id
    rot = data.cam_xmat[cam].reshape(3, 3)  # columns: camera x (right), y (up), z (backwards)
    tan_half = np.tan(np.deg2rad(model.cam_fovy[cam]) / 2)
    table = model.geom("table").id
    geomid = np.zeros(1, dtype=np.int32)
    checked = 0
    for v in range(0, 48, 3):
        for u in range(0, 64, 3):
            # A ray whose component along the optical axis is 1: mj_ray's distance is then the z-depth.
            x = (u + 0.5 - 32) / 24 * tan_half
            y = -(v + 0.5 - 24) / 24 * tan_half
            ray = rot @ np.array([x, y, -1.0])
            z = mujoco.mj_ray(model, data, data.cam_xpos[cam], ray, None, 1, -1, geomid)
            if geomid[0] != table:
                continue
            assert depth_m[v, u] == pytest.approx(z, abs=0.01), (v, u)
            checked += 1
    assert checked > 50
    # Around the table nothing is hit within range: 0 = no measurement.
    assert obs["top_depth"][0, 0, 0] == 0


def test_depth_range_limits_set_far_pixels_to_zero(env_factory):
    env = env_factory(depth_max_m=0.7)
    obs, _ = env.reset(seed=0)
    depth = obs["top_depth"]
    assert depth.max() <= 700 and (depth > 0).any()


def test_seeded_reset_uses_gym_aloha_pose_and_options_override_it(env_factory):
    env = env_factory()
    env.reset(seed=7)
    np.testing.assert_allclose(env.data.qpos[16:19], sample_box_pose(7)[:3], atol=1e-9)
    pose = np.array([0.05, 0.45, 0.05, 1.0, 0.0, 0.0, 0.0])
    env.reset(seed=7, options={"object_pose": pose})
    np.testing.assert_allclose(env.data.qpos[16:], pose, atol=1e-9)
    with pytest.raises(ValueError, match=r"object_pose.*shape \(7,\)"):
        env.reset(options={"object_pose": np.zeros(14)})


def test_same_seed_and_actions_reproduce_the_episode(env_factory):
    runs = []
    for _ in range(2):
        env = env_factory()
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(0)
        for _ in range(5):
            obs, *_ = env.step(obs["agent_pos"] + rng.normal(0, 0.05, 14).astype(np.float32))
        runs.append(obs)
    np.testing.assert_array_equal(runs[0]["agent_pos"], runs[1]["agent_pos"])
    np.testing.assert_array_equal(runs[0]["top_depth"], runs[1]["top_depth"])


def test_stepping_without_rendering_and_rendering_on_demand(env_factory):
    env = env_factory(render_observations=False)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"agent_pos", "velocity"}
    assert env._renderer is None  # no GL context until something is rendered
    obs, *_ = env.step(obs["agent_pos"])
    assert set(obs) == {"agent_pos", "velocity"} and env.observation_space.contains(obs)
    images = env.render_images()
    assert images["pixels"]["top"].shape == (HEIGHT, WIDTH, 3) and images["top_depth"].dtype == np.uint16


def test_truncation_after_episode_length(env_factory):
    env = env_factory(episode_length=3, render_observations=False)
    obs, _ = env.reset(seed=0)
    flags = [env.step(obs["agent_pos"])[3] for _ in range(3)]
    assert flags == [False, False, True]
    assert env._max_episode_steps == 3


def test_phase_info_follows_the_staged_reward(env_factory):
    """Close the right gripper on a cube placed between its open fingers: reward 1 (touched)."""
    env = env_factory(render_observations=False)
    obs, _ = env.reset(seed=0)
    finger = env.physics.named.data.xpos["vx300s_right/right_finger_link"]
    other = env.physics.named.data.xpos["vx300s_right/left_finger_link"]
    centre = (finger + other) / 2
    pose = np.concatenate([centre, [1.0, 0.0, 0.0, 0.0]])
    obs, _ = env.reset(seed=0, options={"object_pose": pose})
    action = obs["agent_pos"].copy()
    action[13] = 0.0  # close the right gripper
    best = {}
    for _ in range(40):
        obs, reward, terminated, _, info = env.step(action)
        best = info
        if terminated:
            break
    assert best["max_reward"] >= 1 and best["phase"] >= 1
    assert best["is_success"] == (best["max_reward"] >= SUCCESS_REWARD)


def test_bad_arguments_list_the_valid_choices(env_factory):
    with pytest.raises(ValueError, match="AlohaInsertion-v0"):
        env_factory(task="AlohaPour-v0")
    with pytest.raises(ValueError, match="background_color"):
        env_factory(scene="foggy")
    with pytest.raises(ValueError, match="front_close"):
        env_factory(cameras=("wrist",))
    env = env_factory()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(14,\)"):
        env.step(np.zeros(7))
