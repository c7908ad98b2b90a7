"""Scenes change appearance only: identical states and depth, RGB that looks like the scene's name."""

import numpy as np
import pytest

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.image_stats import object_and_table_masks, rgb_contrast
from lerobot_focal.envs.phases import INSERTION, TRANSFER_CUBE
from lerobot_focal.envs.scenes import build_model, corrupt_depth

N_STEPS = 12


def _rollout(
    env_factory, task: str, scene: str, severity: float = 1.0
) -> tuple[list[np.ndarray], list[dict]]:
    """Same seed and the same random joint targets in every scene; returns qpos and observations."""
    env = env_factory(task=task, scene=scene, severity=severity, height=48, width=64)
    obs, _ = env.reset(seed=11)
    rng = np.random.default_rng(5)
    qpos, observations = [env.data.qpos.copy()], [obs]
    for _ in range(N_STEPS):
        obs, *_ = env.step(obs["agent_pos"] + rng.normal(0, 0.1, 14).astype(np.float32))
        qpos.append(env.data.qpos.copy())
        observations.append(obs)
    return qpos, observations


@pytest.mark.parametrize("task", [TRANSFER_CUBE, INSERTION])
def test_scenes_share_states_and_depth_but_not_colour(env_factory, task):
    ref_qpos, ref_obs = _rollout(env_factory, task, "normal")
    for scene in SCENES[1:]:
        qpos, obs = _rollout(env_factory, task, scene)
        np.testing.assert_array_equal(np.stack(qpos), np.stack(ref_qpos), err_msg=scene)
        rgb = np.stack([o["pixels"]["top"] for o in obs])
        ref_rgb = np.stack([o["pixels"]["top"] for o in ref_obs])
        depth = np.stack([o["top_depth"] for o in obs])
        ref_depth = np.stack([o["top_depth"] for o in ref_obs])
        if scene == "depth_noise":
            np.testing.assert_array_equal(rgb, ref_rgb)
            assert not np.array_equal(depth, ref_depth)
        else:
            np.testing.assert_array_equal(depth, ref_depth, err_msg=scene)
            assert not np.array_equal(rgb, ref_rgb), scene


def _first_frame(env_factory, task: str, scene: str, severity: float = 1.0):
    env = env_factory(task=task, scene=scene, severity=severity, height=96, width=128)
    obs, _ = env.reset(seed=2)
    return env, obs["pixels"]["top"].astype(np.float64)


@pytest.mark.parametrize("task", [TRANSFER_CUBE, INSERTION])
def test_scene_appearance_matches_its_name(env_factory, task):
    env, normal = _first_frame(env_factory, task, "normal")
    objects, table = object_and_table_masks(env, "top")
    assert objects.sum() > 5 and table.sum() > 1000

    def chroma(img, mask):  # mean (max - min) over the colour channels
        return float((img.max(-1) - img.min(-1))[mask].mean())

    _, dim = _first_frame(env_factory, task, "dim")
    assert dim.mean() < 0.3 * normal.mean()

    _, over = _first_frame(env_factory, task, "overexposed")
    assert over[table].mean() > 2 * normal[table].mean()
    assert chroma(over, objects) < 0.5 * chroma(normal, objects)  # washed-out object colour

    def dark_share(img):  # share of the table at less than half the brightness of its lit part
        lum = img.mean(-1)[table]
        return float((lum < 0.5 * np.percentile(lum, 90)).mean())

    _, shadow = _first_frame(env_factory, task, "shadow")
    assert dark_share(shadow) > 0.25 and dark_share(normal) < 0.05  # hard stripes across the workspace

    def contrast(img):
        return rgb_contrast(img, objects, table)

    # Paper Table 3: lights removed, objects nearly (not exactly) the table's colour; measured ~15 (cube)
    # and ~10 (peg and socket) of 255, against ~85 and ~50 in `normal`.
    _, bg = _first_frame(env_factory, task, "background_color")
    assert contrast(normal) > 40
    assert 3 < contrast(bg) < 0.35 * contrast(normal)
    assert bg.mean() < 0.2 * normal.mean()  # dark, ambient light only, but not black
    assert bg[table].mean() > 4
    _, camouflage = _first_frame(env_factory, task, "camouflage")
    assert contrast(camouflage) < 0.5  # objects recoloured to the table: gone from RGB


def test_depth_noise_is_sensor_like_and_seeded():
    rng = np.random.default_rng
    clean = np.full((60, 80), 1.0, dtype=np.float32)
    clean[20:40, 30:50] = 0.8  # an object 20 cm above the background
    noisy = corrupt_depth(clean, rng(0))
    np.testing.assert_array_equal(noisy, corrupt_depth(clean, rng(0)))
    holes = noisy == 0
    assert 0.01 < holes.mean() < 0.5
    edge = np.zeros_like(holes)
    edge[19:21, 30:50] = edge[39:41, 30:50] = True
    assert holes[edge].mean() > 3 * holes[~edge].mean()  # dropouts concentrate on depth edges
    error = np.abs(noisy - clean)[~holes]
    assert 0.001 < error.mean() < 0.02


def test_build_model_pins_statistics_and_sets_render_quality():
    stock, _ = build_model(TRANSFER_CUBE, "normal", height=120, width=160)
    shadow, look = build_model(TRANSFER_CUBE, "shadow", height=120, width=160, shadow_map_size=512)
    assert shadow.stat.extent == stock.stat.extent
    assert shadow.vis.quality.shadowsize == 512 and stock.vis.quality.shadowsize == 1024
    assert stock.vis.quality.offsamples == 0 and (
        stock.vis.global_.offwidth,
        stock.vis.global_.offheight,
    ) == (160, 120)
    big, _ = build_model(TRANSFER_CUBE, "overexposed", height=480, width=640)
    assert big.vis.quality.shadowsize == 4096 and big.vis.quality.offsamples == 4
    assert not look.fog and build_model(TRANSFER_CUBE, "overexposed", height=8, width=8)[1].fog
    assert stock.nbody == shadow.nbody - 1 and stock.nv == shadow.nv
    for scene in ("background_color", "camouflage"):  # ambient light only
        model, _ = build_model(TRANSFER_CUBE, scene, height=8, width=8)
        assert model.nlight == 0 and not model.vis.headlight.diffuse.any()


def test_severity_moves_each_scene_from_normal_to_itself_with_states_and_depth_unchanged(env_factory):
    """Severity 0 renders `normal` exactly, 1 the scene as before; at 0.5 the states and depth are
    `normal`'s and the colour lies between the two ends (or, for depth_noise, the depth does)."""
    ref_qpos, ref_obs = _rollout(env_factory, TRANSFER_CUBE, "normal")
    ref_rgb = np.stack([o["pixels"]["top"] for o in ref_obs])
    ref_depth = np.stack([o["top_depth"] for o in ref_obs])
    for scene in SCENES[1:]:
        by_severity = {}
        for severity in (0.0, 0.5, 1.0):
            qpos, obs = _rollout(env_factory, TRANSFER_CUBE, scene, severity)
            np.testing.assert_array_equal(np.stack(qpos), np.stack(ref_qpos), err_msg=f"{scene} {severity}")
            by_severity[severity] = (
                np.stack([o["pixels"]["top"] for o in obs]).astype(np.float64),
                np.stack([o["top_depth"] for o in obs]),
            )
        rgb0, depth0 = by_severity[0.0]
        np.testing.assert_array_equal(rgb0, ref_rgb, err_msg=scene)
        np.testing.assert_array_equal(depth0, ref_depth, err_msg=scene)
        (rgb_half, depth_half), (rgb_full, depth_full) = by_severity[0.5], by_severity[1.0]
        if scene == "depth_noise":
            invalid = [np.mean(d == 0) for d in (ref_depth, depth_half, depth_full)]
            assert invalid[0] < invalid[1] < invalid[2], invalid
            continue
        np.testing.assert_array_equal(depth_half, ref_depth, err_msg=scene)
        # Halfway in colour: nearer to each end than the two ends are to each other.
        gap = np.abs(rgb_full - ref_rgb).mean()
        assert np.abs(rgb_half - ref_rgb).mean() < gap and np.abs(rgb_half - rgb_full).mean() < gap, scene
        assert np.abs(rgb_half - ref_rgb).mean() > 0, scene


def test_luminance_follows_the_severity_of_dim_and_overexposed(env_factory):
    levels = {}
    for scene in ("dim", "overexposed"):
        levels[scene] = [
            _first_frame(env_factory, TRANSFER_CUBE, scene, s)[1].mean() for s in (0.0, 0.5, 1.0)
        ]
    assert levels["dim"][0] > levels["dim"][1] > levels["dim"][2]
    assert levels["overexposed"][0] < levels["overexposed"][1] < levels["overexposed"][2]


def test_severity_outside_zero_to_one_is_refused():
    from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig

    with pytest.raises(ValueError, match=r"`severity` must lie in \[0, 1\].*Got 1.5"):
        AlohaRGBDEnvConfig(scene="dim", severity=1.5)
    with pytest.raises(ValueError, match=r"`severity` must lie in \[0, 1\]"):
        build_model(TRANSFER_CUBE, "shadow", severity=-0.1, height=8, width=8)
    assert AlohaRGBDEnvConfig(scene="dim", severity=0.5).gym_kwargs["severity"] == 0.5
