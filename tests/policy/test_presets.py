"""The policy presets of configs/policy/: the only place besides FocalCVAEConfig that holds a setting."""

import dataclasses
from pathlib import Path

import draccus
import lerobot.policies  # noqa: F401  (registers LeRobot's policy configs, as lerobot-train does)
import pytest
import yaml
from lerobot.configs.train import TrainPipelineConfig

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.presets import (
    PRESET_DIR,
    default_policy_fields,
    load_preset,
    preset_names,
    preset_path,
    resolved_policy_fields,
)

REPO = Path(__file__).resolve().parents[2]
REPO_PRESETS = sorted((REPO / "configs" / "policy").glob("*.yaml"))


def _declared_defaults(cls) -> dict:
    return {
        f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()
        for f in dataclasses.fields(cls)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }


def test_the_package_ships_the_repositorys_presets():
    assert PRESET_DIR.resolve() == (REPO / "configs" / "policy").resolve()
    assert preset_names() == [p.stem for p in REPO_PRESETS] and len(REPO_PRESETS) >= 3


@pytest.mark.parametrize("path", REPO_PRESETS, ids=lambda p: p.stem)
def test_a_preset_names_known_fields_and_only_what_differs_from_the_defaults(path):
    raw = yaml.safe_load(path.read_text())
    policy = {k: v for k, v in raw.pop("policy").items() if k != "type"}
    defaults = _declared_defaults(FocalCVAEConfig)
    assert not set(policy) - set(defaults), f"{path.name}: unknown policy fields"
    lists_as_tuples = {k: tuple(v) if isinstance(v, list) else v for k, v in policy.items()}
    redundant = [k for k, v in lists_as_tuples.items() if defaults[k] == v]
    assert not redundant, f"{path.name} sets {redundant} to FocalCVAEConfig's defaults"
    train_defaults = _declared_defaults(TrainPipelineConfig)
    assert not set(raw) - set(train_defaults), f"{path.name}: unknown training keys"
    redundant = [k for k, v in raw.items() if train_defaults[k] == v]
    assert not redundant, f"{path.name} sets {redundant} to TrainPipelineConfig's defaults"


@pytest.mark.parametrize("path", REPO_PRESETS, ids=lambda p: p.stem)
def test_lerobot_train_reads_a_preset_as_the_resolved_fields(path):
    """What `lerobot-train --config_path` builds is the dataclass defaults overlaid with the preset."""
    train = draccus.parse(TrainPipelineConfig, args=["--dataset.repo_id=local/x", f"--config_path={path}"])
    resolved = resolved_policy_fields(path.stem)
    # n_action_steps None: the chunk size, set in __post_init__; device: LeRobot's fallback to one that
    # exists ("cuda" on a machine without it).
    derived = {"n_action_steps", "device"}
    differ = {
        name: (getattr(train.policy, name), value)
        for name, value in resolved.items()
        if name not in derived and getattr(train.policy, name) != value
    }
    assert not differ, differ
    assert train.policy.n_action_steps == resolved["chunk_size"]


def test_bad_preset_names_and_fields_are_refused(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"Policy preset 'huge' must be one of \['focal_cvae_cpu'"):
        preset_path("huge")
    bad = tmp_path / "bad.yaml"
    bad.write_text("policy:\n  type: focal_cvae\n  dim_modle: 64\n")
    monkeypatch.setattr("lerobot_focal.policy.presets.PRESET_DIR", tmp_path)
    load_preset.cache_clear()
    try:
        with pytest.raises(ValueError, match=r"\['dim_modle'\] are not FocalCVAEConfig fields"):
            load_preset("bad")
    finally:
        load_preset.cache_clear()


def test_no_preset_means_the_dataclass_defaults():
    assert resolved_policy_fields(None) == default_policy_fields()
    assert resolved_policy_fields(None)["dim_model"] == FocalCVAEConfig().dim_model == 512
    assert resolved_policy_fields("focal_cvae_cpu")["dim_model"] == 256
