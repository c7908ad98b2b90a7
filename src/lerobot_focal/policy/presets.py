"""The policy presets: `configs/policy/<name>.yaml`, `lerobot-train --config_path` files that set only what
differs from `FocalCVAEConfig`'s defaults (and from LeRobot's `TrainPipelineConfig` for the training keys).

The dataclass holds the product defaults; a preset is the one other place a setting lives. The benchmark
reads its model settings from here (`resolved_policy_fields`) instead of restating widths, and gives ACT
the same transformer widths, chunk and learning rates.

The folder ships inside the package (`lerobot_focal/configs` links to the repository's `configs/`), so a
wheel install finds the presets as a checkout does.
"""

import dataclasses
import functools
from pathlib import Path

import yaml

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

PRESET_DIR = Path(__file__).resolve().parents[1] / "configs" / "policy"
# Keys of a preset's `policy:` mapping that are not config fields.
_NOT_FIELDS = ("type",)


def preset_names() -> list[str]:
    """The presets of `PRESET_DIR`, by file stem."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def preset_path(name: str) -> Path:
    path = PRESET_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"Policy preset {name!r} must be one of {preset_names()} (in {PRESET_DIR}).")
    return path


@functools.cache
def load_preset(name: str) -> dict:
    """The whole preset `name`: its `policy:` mapping (as a dict) and its training keys, as in the file.

    Raises:
        ValueError: no such preset, or its `policy:` mapping names a field FocalCVAEConfig lacks.
    """
    path = preset_path(name)
    preset = yaml.safe_load(path.read_text()) or {}
    policy = preset.get("policy")
    if not isinstance(policy, dict) or policy.get("type") != "focal_cvae":
        raise ValueError(f"{path} must hold a `policy:` mapping with `type: focal_cvae`. Got {policy!r}.")
    known = {f.name for f in dataclasses.fields(FocalCVAEConfig)}
    unknown = sorted(set(policy) - known - set(_NOT_FIELDS))
    if unknown:
        raise ValueError(f"{path}: `policy` fields {unknown} are not FocalCVAEConfig fields.")
    return preset


def preset_policy_fields(name: str | None) -> dict[str, object]:
    """The fields preset `name` sets (lists as tuples), {} for None (the dataclass defaults)."""
    if name is None:
        return {}
    policy = load_preset(name)["policy"]
    return {k: tuple(v) if isinstance(v, list) else v for k, v in policy.items() if k not in _NOT_FIELDS}


def default_policy_fields() -> dict[str, object]:
    """FocalCVAEConfig's declared defaults, field by field (before `__post_init__` derives any)."""
    defaults = {}
    for f in dataclasses.fields(FocalCVAEConfig):
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            defaults[f.name] = f.default_factory()
    return defaults


def resolved_policy_fields(name: str | None) -> dict[str, object]:
    """Every field's value under preset `name`: the dataclass defaults, then what the preset sets."""
    return {**default_policy_fields(), **preset_policy_fields(name)}
