"""AlohaRGBDEnvConfig through LeRobot's env plumbing: features, vector envs, preprocessors."""

import re
import subprocess
import sys
from pathlib import Path

import draccus
import numpy as np
import pytest
import torch
import yaml
from lerobot.configs import FeatureType
from lerobot.envs import env_to_policy_features
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env_config
from lerobot.envs.utils import preprocess_observation

from lerobot_focal.constants import TASK_IDS
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES, AlohaRGBDEnvConfig
from lerobot_focal.envs.env_presets import (
    PRESET_SEVERITIES,
    PRESET_SIZES,
    all_presets,
    preset_yaml,
    write_presets,
)

REPO = Path(__file__).resolve().parents[2]


def make_config(**overrides) -> AlohaRGBDEnvConfig:
    kwargs = {"observation_height": 48, "observation_width": 64, "episode_length": 5}
    kwargs.update(overrides)
    return AlohaRGBDEnvConfig(**kwargs)


def test_config_module_does_not_import_mujoco():
    code = (
        "import sys, lerobot_focal.envs.configuration_aloha_rgbd\n"
        "print(sorted(m for m in ('mujoco', 'gym_aloha', 'dm_control') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_registered_and_features_describe_every_camera():
    assert EnvConfig.get_choice_class("aloha_rgbd") is AlohaRGBDEnvConfig
    cfg = make_env_config("aloha_rgbd", cameras=("top", "angle"), observation_height=48, observation_width=64)
    policy_features = env_to_policy_features(cfg)
    assert {key: (ft.type, ft.shape) for key, ft in policy_features.items()} == {
        "action": (FeatureType.ACTION, (14,)),
        "observation.state": (FeatureType.STATE, (14,)),
        "observation.velocity": (FeatureType.STATE, (14,)),
        "observation.images.top": (FeatureType.VISUAL, (3, 48, 64)),
        "observation.images.top_depth": (FeatureType.VISUAL, (1, 48, 64)),
        "observation.images.angle": (FeatureType.VISUAL, (3, 48, 64)),
        "observation.images.angle_depth": (FeatureType.VISUAL, (1, 48, 64)),
    }


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"task": "AlohaPour-v0"}, r"`task` must be one of .*AlohaTransferCube-v0"),
        ({"scene": "night"}, r"`scene` must be one of .*'dim'"),
        ({"cameras": ("top", "wrist")}, r"`cameras` must be distinct names of .*'left_wrist'"),
        ({"cameras": ("top", "top")}, r"`cameras` must be distinct"),
        ({"cameras": ()}, r"`cameras` must name at least one camera"),
        ({"fps": 30}, r"`fps` must be gym-aloha's control rate 50"),
        ({"depth_min_m": 2.0, "depth_max_m": 1.0}, r"`depth_min_m` and `depth_max_m`"),
        ({"observation_height": 0}, r"`observation_height` and `observation_width` must be positive"),
        ({"multisampling": -1}, r"`multisampling` must be >= 0"),
        ({"severity": 2.0}, r"`severity` must lie in \[0, 1\]"),
    ],
)
def test_invalid_config_values_are_rejected(overrides, match):
    with pytest.raises(ValueError, match=match):
        make_config(**overrides)


@pytest.mark.parametrize("preset", sorted((REPO / "configs" / "env").glob("*.yaml")), ids=lambda p: p.stem)
def test_presets_decode_to_valid_configs(preset):
    """Presets are named <task>_<H>x<W>_<scene>[_severity<s>].yaml and say what their name says."""
    cfg = draccus.decode(EnvConfig, yaml.safe_load(preset.read_text())["env"])
    task, size, scene, severity = re.fullmatch(
        r"(transfer_cube|insertion)_(\d+x\d+)_([a-z_]+?)(?:_severity([\d.]+))?", preset.stem
    ).groups()
    assert isinstance(cfg, AlohaRGBDEnvConfig)
    assert cfg.task == TASK_IDS[task]
    assert cfg.scene == scene and f"{cfg.observation_height}x{cfg.observation_width}" == size
    assert cfg.severity == (1.0 if severity is None else float(severity))


def test_env_presets_are_current():
    """configs/env/ holds exactly the generated presets (run scripts/generate_env_presets.py if not)."""
    on_disk = {p.name: p.read_text() for p in (REPO / "configs" / "env").glob("*.yaml")}
    generated = all_presets()
    assert sorted(on_disk) == sorted(generated)
    stale = [name for name, text in generated.items() if on_disk[name] != text]
    assert not stale, f"stale presets, run `python scripts/generate_env_presets.py`: {stale}"
    # Every scene at each preset severity, `normal` (no dial) once.
    scenes = 1 + (len(SCENES) - 1) * len(PRESET_SEVERITIES)
    assert len(generated) == len(TASK_IDS) * len(PRESET_SIZES) * scenes


def test_write_presets_reports_foreign_files_and_keeps_them(tmp_path):
    (tmp_path / "my_own.yaml").write_text("env: {type: aloha_rgbd}\n")
    written, stale = write_presets(tmp_path)
    assert len(written) == len(all_presets()) and stale == [tmp_path / "my_own.yaml"]
    assert (tmp_path / "my_own.yaml").read_text() == "env: {type: aloha_rgbd}\n"
    assert write_presets(tmp_path)[0] == []  # nothing rewritten when current
    with pytest.raises(ValueError, match=r"`scene` must be one of"):
        preset_yaml("transfer_cube", 120, 160, "foggy")


def _policy_batch(cfg, vec, obs):
    pre, post = cfg.get_env_processors()
    batch = pre(preprocess_observation(obs))
    assert post.steps == []
    return batch


def test_sync_vector_env_through_lerobot_preprocessing():
    cfg = make_config()
    envs = cfg.create_envs(n_envs=2, use_async_envs=False)
    vec = envs["aloha_rgbd"][0]
    try:
        obs, _ = vec.reset(seed=[0, 1])
        batch = _policy_batch(cfg, vec, obs)
        assert batch["observation.images.top"].shape == (2, 3, 48, 64)
        assert batch["observation.images.top"].dtype == torch.float32
        assert batch["observation.images.top"].min() >= 0.0 and batch["observation.images.top"].max() <= 1.0
        depth = batch["observation.images.top_depth"]
        assert depth.shape == (2, 1, 48, 64) and depth.dtype == torch.float32
        np.testing.assert_array_equal(depth[:, 0].numpy(), obs["top_depth"][..., 0].astype(np.float32))
        assert 400 < depth[depth > 0].median() < 1200  # millimetres: table about 0.8 m below the camera
        assert batch["observation.state"].shape == (2, 14) and batch["observation.velocity"].shape == (2, 14)
        assert "observation.top_depth" not in batch
        assert vec.call("_max_episode_steps")[0] == 5
        assert vec.call("task_description")[0].startswith("Pick up the cube")
        for _ in range(5):
            obs, reward, terminated, truncated, info = vec.step(obs["agent_pos"])
        assert truncated.all() and not terminated.any()
        assert "is_success" in info["final_info"] and "phase" in info["final_info"]
    finally:
        vec.close()


@pytest.mark.slow
def test_async_vector_env_renders_in_forkserver_workers():
    cfg = make_config(scene="dim")
    vec = cfg.create_envs(n_envs=2, use_async_envs=True)["aloha_rgbd"][0]
    try:
        obs, _ = vec.reset(seed=[0, 1])
        obs, *_ = vec.step(obs["agent_pos"])
        batch = _policy_batch(cfg, vec, obs)
        assert batch["observation.images.top"].shape == (2, 3, 48, 64)
        assert (batch["observation.images.top_depth"] > 0).any()
        frames = vec.call("render")
        assert len(frames) == 2 and frames[0].shape == (48, 64, 3)
    finally:
        vec.close()


@pytest.mark.slow
def test_lerobot_eval_names_a_bad_env_field_in_one_line(tmp_path):
    cmd = [
        str(Path(sys.executable).parent / "lerobot-eval"),
        f"--policy.path={tmp_path}",  # never read: the env config fails first
        "--env.type=aloha_rgbd",
        "--env.scene=bogus",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("lerobot-eval: error: `scene` must be one of ['normal', 'dim'")
    assert last.endswith("Got 'bogus'.")
