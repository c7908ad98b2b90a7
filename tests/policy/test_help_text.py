"""`--help` of the policy and the env: every field has a sentence and a default, and the scenes and
cameras are named."""

import re

import pytest
from draccus.argparsing import ArgumentParser

from lerobot_focal.envs.configuration_aloha_rgbd import CAMERAS, SCENES, AlohaRGBDEnvConfig
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

# LeRobot's own fields of PreTrainedConfig / EnvConfig: their help is LeRobot's.
LEROBOT_FIELDS = {
    "input_features",
    "output_features",
    "repo_id",
    "normalization_mapping",
    "features",
    "features_map",
    "max_parallel_tasks",
    "disable_env_checker",
}


def _help(cls) -> str:
    return ArgumentParser(cls).parser.format_help()


@pytest.mark.parametrize("cls", [FocalCVAEConfig, AlohaRGBDEnvConfig])
def test_every_field_has_help_and_a_default(cls):
    lines = _help(cls).splitlines()
    bare = []
    for i, line in enumerate(lines):
        if match := re.match(r"^  --(\S+)", line):
            following = lines[i + 1] if i + 1 < len(lines) else ""
            described = "(default:" in line or (following.strip() and not following.startswith("  --"))
            if not described and match.group(1) not in LEROBOT_FIELDS:
                bare.append(match.group(1))
    assert bare == []


def test_the_env_help_names_every_scene_and_camera():
    text = " ".join(_help(AlohaRGBDEnvConfig).split())
    for name in (*SCENES, *CAMERAS):
        assert name in text
    assert "(default: 480)" in text and "(default: 640)" in text


def test_the_loss_help_sits_under_its_own_field():
    text = " ".join(_help(FocalCVAEConfig).split("options:", 1)[1].split())
    loss = text.index("--reconstruction_loss")
    dropout = text.index("--modality_dropout")
    assert "l1" in text[loss:dropout] and "mse" in text[loss:dropout]
    assert "held-out action error" not in text[dropout : dropout + 400]
