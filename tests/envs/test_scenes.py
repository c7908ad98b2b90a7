"""Scenes change appearance only: identical states and depth, RGB that looks like the scene's name."""

import numpy as np
import pytest

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import INSERTION, TRANSFER_CUBE
from lerobot_focal.envs.scenes import OBJECT_GEOMS, build_model, corrupt_depth
from tests.envs.conftest import segmentation

N_STEPS = 12


def _rollout(env_factory, task: str, scene: str) -> tuple[list[np.ndarray], list[dict]]:
    """Same seed and the same random joint targets in every scene; returns qpos and observations."""
    env = env_factory(task=task, scene=scene, height=48, width=64)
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


def _first_frame(env_factory, task: str, scene: str):
    env = env_factory(task=task, scene=scene, height=96, width=128)
    obs, _ = env.reset(seed=2)
    return env, obs["pixels"]["top"].astype(np.float64)


def _masks(env, task):
    seg = segmentation(env, "top")
    objects = np.isin(seg, [env.model.geom(name).id for name in OBJECT_GEOMS[task]])
    table = seg == env.model.geom("table").id
    return objects, table


@pytest.mark.parametrize("task", [TRANSFER_CUBE, INSERTION])
def test_scene_appearance_matches_its_name(env_factory, task):
    env, normal = _first_frame(env_factory, task, "normal")
    objects, table = _masks(env, task)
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

    def contrast(img):  # mean over the colour channels of |mean object colour - mean table colour|
        return float(np.abs(img[objects].mean(0) - img[table].mean(0)).mean())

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
