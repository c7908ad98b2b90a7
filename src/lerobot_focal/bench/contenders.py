"""The benchmark's contenders as `lerobot-train` flags.

| contender        | paper row          | policy                                       | dataset view it trains on |
| ---------------- | ------------------ | -------------------------------------------- | ------------------------- |
| `act`            | ACT                | LeRobot `act`                                | RGB only                  |
| `act_depth`      | baseline + depth   | LeRobot `act`, depth as a 2nd 3-channel cam  | RGB + depth-as-RGB        |
| `act_trainable_norm` | ACT, equal trunk | `act_trainable_norm` (ACT, batch-norm trunk) | RGB only                  |
| `act_depth_trainable_norm` | baseline + depth, equal trunk | `act_trainable_norm`, depth as above | RGB + depth-as-RGB |
| `baseline`       | baseline           | `focal_cvae`, no depth, no MFA, no saliency  | RGB-D (depth unused)      |
| `baseline_mfa`   | baseline + MFA     | `focal_cvae`, no depth, MFA                  | RGB-D (depth unused)      |
| `baseline_sat`   | baseline + SAT     | `focal_cvae`, no depth, saliency attention   | RGB-D (depth unused)      |
| `baseline_depth` | baseline + depth   | `focal_cvae`, depth, no MFA, no saliency     | RGB-D                     |
| `focal_cvae`     | Focal-CVAE (ours)  | `focal_cvae`, everything on                  | RGB-D                     |
| `focal_cvae_paper` | Focal-CVAE, the paper's settings | `focal_cvae` with the paper's loss and saliency sites | RGB-D |

The library's presets train these. Pilot variants (settings of `focal_cvae` chosen with the held-out
signal, augmentations) are data, read by name after this table from the pilot file a study preset names
(`contenders_file` of studies/presets/*.yaml; lerobot-focal-bench sets `$LEROBOT_FOCAL_PILOTS` to it),
else the checkout's `studies/pilot_contenders.yaml`. A training seed is no contender: a preset's `seeds`
train every run once per seed.

How depth reaches ACT's 3-channel ResNet in `act_depth`: each depth map (mm) is clipped to
[DEPTH_RGB_NEAR_MM, DEPTH_RGB_FAR_MM], scaled linearly to 0-255 and repeated over three channels
(`lerobot_focal.envs.depth_codec`); invalid pixels are 0. The dataset view stores it as an ordinary colour
video under the depth key, the env renders it the same way (`--env.depth_as_rgb=true`), and ACT
normalises it with the dataset's mean/std like any camera.
"""

import functools
import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Literal, get_args

import yaml
from lerobot.transforms.transforms import ImageTransformsConfig

from lerobot_focal.bench.presets import BenchPreset
from lerobot_focal.policy.presets import preset_policy_fields, resolved_policy_fields

DatasetView = Literal["rgbd", "rgb", "depth_rgb"]
PolicyType = Literal["act", "act_trainable_norm", "focal_cvae"]
# The fields ACT (LeRobot's ACTConfig) shares with focal_cvae, given the values of the preset's model.
SHARED_WITH_ACT = (
    "dim_model",
    "n_heads",
    "dim_feedforward",
    "n_vae_encoder_layers",
    "latent_dim",
    "chunk_size",
    "optimizer_lr",
    "optimizer_lr_backbone",
    "vision_backbone",
)
# The fields that make focal_cvae the paper's method rather than a variant of it (`focal_cvae_paper`).
PAPER_METHOD_FIELDS = ("reconstruction_loss", "saliency_sites", "depth_gate", "modality_embedding")
AUGMENTATION = "--dataset.image_transforms.enable=true"
# LeRobot's default augmentation less its geometric warp: the colour frame stays aligned with the
# (never augmented) depth map and with the actions. draccus takes the transform dict as JSON.
PHOTOMETRIC_TRANSFORMS = "--dataset.image_transforms.tfs=" + json.dumps(
    {
        name: {"weight": tf.weight, "type": tf.type, "kwargs": tf.kwargs}
        for name, tf in ImageTransformsConfig().tfs.items()
        if tf.type != "RandomAffine"
    }
)


@dataclass(frozen=True)
class Contender:
    name: str
    paper_row: str
    policy_type: PolicyType
    view: DatasetView
    # focal_cvae switches (ignored for ACT).
    use_depth: bool = True
    use_mfa: bool = True
    use_saliency: bool = True
    # focal_cvae settings that differ from the preset's policy preset: field name -> value.
    overrides: dict[str, object] = field(default_factory=dict)
    # Further `lerobot-train` flags of this variant (e.g. LeRobot's image augmentation).
    extra_flags: tuple[str, ...] = ()
    # The contenders its rollouts are compared with, cell by cell (Fisher test in results.md).
    rivals: tuple[str, ...] = ()

    def policy_fields(self, preset: BenchPreset) -> dict[str, object]:
        """Config fields of this contender's policy (also what `studies/efficiency.py --preset` builds).

        focal_cvae: the preset's policy preset (`BenchPreset.policy_preset`) as it is, then the ablation
        switches and this contender's overrides. ACT: that model's transformer widths, chunk and learning
        rates, its encoder as deep as focal_cvae's without MFA. Every contender: the preset's device and
        precision, random trunk weights (nothing is downloaded)."""
        model = resolved_policy_fields(preset.policy_preset)
        machine = {"device": preset.device, "use_amp": preset.use_amp, "pretrained_backbone_weights": None}
        shared = {name: model[name] for name in SHARED_WITH_ACT}
        if self.policy_type == "focal_cvae":
            return {
                **machine,
                **shared,
                **{k: v for k, v in preset_policy_fields(preset.policy_preset).items() if k != "push_to_hub"},
                **machine,
                "use_depth": self.use_depth,
                "use_mfa": self.use_mfa,
                "use_saliency": self.use_saliency,
                **self.overrides,
            }
        act = {
            **machine,
            **shared,
            "n_action_steps": model["chunk_size"],
            "n_encoder_layers": model["n_encoder_layers_without_mfa"],
        }
        if self.policy_type == "act_trainable_norm":  # its trunk norm follows focal_cvae's rule ("auto")
            return {**act, "backbone_norm": "auto"}
        return act

    def train_flags(self, preset: BenchPreset) -> list[str]:
        """`lerobot-train` flags: the policy type and `policy_fields` as `--policy.*`, then extra flags."""
        return [
            f"--policy.type={self.policy_type}",
            "--policy.push_to_hub=false",
            *(f"--policy.{name}={_flag_value(value)}" for name, value in self.policy_fields(preset).items()),
            *self.extra_flags,
        ]


def _flag_value(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple | list):
        return "[" + ",".join(str(v) for v in value) + "]"
    return str(value)


CONTENDERS = {
    c.name: c
    for c in (
        Contender("act", "ACT", "act", "rgb"),
        Contender("act_depth", "ACT + depth (baseline + depth)", "act", "depth_rgb"),
        # LeRobot's ACT with the trunk normalised as focal_cvae's is (`act_trainable_norm`): trained from
        # random weights, stock ACT's frozen batch norm is no normalisation at all.
        Contender("act_trainable_norm", "ACT, trainable trunk norm", "act_trainable_norm", "rgb"),
        Contender(
            "act_depth_trainable_norm",
            "ACT + depth, trainable trunk norm (baseline + depth)",
            "act_trainable_norm",
            "depth_rgb",
        ),
        Contender(
            "baseline", "baseline", "focal_cvae", "rgbd", use_depth=False, use_mfa=False, use_saliency=False
        ),
        Contender(
            "baseline_mfa", "baseline + MFA", "focal_cvae", "rgbd", use_depth=False, use_saliency=False
        ),
        Contender("baseline_sat", "baseline + SAT", "focal_cvae", "rgbd", use_depth=False, use_mfa=False),
        Contender(
            "baseline_depth", "baseline + depth", "focal_cvae", "rgbd", use_mfa=False, use_saliency=False
        ),
        Contender(
            "focal_cvae",
            "Focal-CVAE (ours)",
            "focal_cvae",
            "rgbd",
            rivals=("act_trainable_norm", "act_depth_trainable_norm", "act", "act_depth"),
        ),
        # The paper's method at the preset's sizes: the settings of the paper's policy preset
        # (configs/policy/focal_cvae_paper.yaml) that are not sizes, weights or machine, so none of the
        # departures `focal_cvae`'s defaults may add (docs/policy.md). Random trunks as every contender here
        # (the paper fine-tunes ImageNet weights; nothing is downloaded).
        Contender(
            "focal_cvae_paper",
            "Focal-CVAE, the paper's settings",
            "focal_cvae",
            "rgbd",
            overrides={
                name: value
                for name, value in resolved_policy_fields("focal_cvae_paper").items()
                if name in PAPER_METHOD_FIELDS
            },
        ),
    )
}


# The pilot file: this environment variable names one, else the checkout's (the package runs from
# `<repo>/src` in an editable install; in a wheel install the default path does not exist).
PILOTS_ENV = "LEROBOT_FOCAL_PILOTS"
DEFAULT_PILOTS = Path(__file__).resolve().parents[3] / "studies" / "pilot_contenders.yaml"
# `extra_flags` tokens of the pilot file and the `lerobot-train` flags they stand for.
FLAG_TOKENS = {"augmentation": AUGMENTATION, "photometric": PHOTOMETRIC_TRANSFORMS}
_REQUIRED = ("paper_row", "policy_type", "view")
_SWITCHES = ("use_depth", "use_mfa", "use_saliency")


def pilots_path() -> Path:
    """The pilot file: `$LEROBOT_FOCAL_PILOTS` if set, else `<repo>/studies/pilot_contenders.yaml`."""
    return Path(os.environ.get(PILOTS_ENV) or DEFAULT_PILOTS)


def pilot_contenders(path: Path | None = None) -> dict[str, Contender]:
    """The contenders of the pilot file (`pilots_path()` unless given), by name; {} if it does not exist.

    Raises:
        ValueError: an entry is not a contender (a missing or unknown field, a bad value, a library
            contender's name, rivals that name no contender).
    """
    path = pilots_path() if path is None else path
    if not path.is_file():
        return {}
    return dict(_read_pilots(path.resolve(), path.stat().st_mtime_ns))


# The runner and the reports look contenders up once per run and label: the file is parsed once per
# version (its modification time is part of the key, so an edited file is read again).
@functools.lru_cache(maxsize=8)
def _read_pilots(path: Path, mtime_ns: int) -> dict[str, Contender]:
    # libyaml's loader when PyYAML has it: the pure-Python one is a few hundred times slower.
    entries = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)) or {}
    if not isinstance(entries, dict):
        raise ValueError(f"{path} must map contender names to their fields. Got {type(entries).__name__}.")
    pilots = {name: _pilot(name, entry, path) for name, entry in entries.items()}
    known = {**CONTENDERS, **pilots}
    for pilot in pilots.values():
        unknown = [n for n in pilot.rivals if n not in known]
        if unknown:
            raise ValueError(
                f"Pilot contender {pilot.name!r} in {path}: `rivals` must name contenders. "
                f"Got unknown {unknown}."
            )
    return pilots


def _pilot(name: str, entry: object, path: Path) -> Contender:
    """One entry of the pilot file as a Contender: lists as tuples, flag tokens expanded."""
    where = f"Pilot contender {name!r} in {path}"
    if name in CONTENDERS:
        raise ValueError(f"{where}: the name is a library contender's; a pilot needs a name of its own.")
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a mapping of Contender fields. Got {entry!r}.")
    valid = [f.name for f in fields(Contender) if f.name != "name"]
    unknown = sorted(set(entry) - set(valid))
    missing = [f for f in _REQUIRED if f not in entry]
    if unknown or missing:
        raise ValueError(
            f"{where}: its fields must be among {valid} and include {list(_REQUIRED)}. Got {sorted(entry)}."
        )
    for key, allowed in (("policy_type", get_args(PolicyType)), ("view", get_args(DatasetView))):
        if entry[key] not in allowed:
            raise ValueError(f"{where}: `{key}` must be one of {list(allowed)}. Got {entry[key]!r}.")
    for key in _SWITCHES:
        if not isinstance(entry.get(key, True), bool):
            raise ValueError(f"{where}: `{key}` must be true or false. Got {entry[key]!r}.")
    overrides = entry.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise ValueError(f"{where}: `overrides` must map config fields to values. Got {overrides!r}.")
    return Contender(
        name=name,
        **{
            **entry,
            "overrides": {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()},
            "extra_flags": tuple(_expand_flag(flag, where) for flag in entry.get("extra_flags") or ()),
            "rivals": tuple(entry.get("rivals") or ()),
        },
    )


def _expand_flag(flag: object, where: str) -> str:
    """A `--flag` as it is, a token of FLAG_TOKENS as the flag it stands for."""
    if not isinstance(flag, str) or not (flag.startswith("--") or flag in FLAG_TOKENS):
        raise ValueError(
            f"{where}: each of `extra_flags` must be a `--flag` or one of {list(FLAG_TOKENS)}. Got {flag!r}."
        )
    # One seed mechanism: the runner passes each run's seed (`BenchPreset.seeds`, in the run's label).
    if flag.split("=")[0] == "--seed":
        raise ValueError(
            f"{where}: `extra_flags` must not set `--seed`; a preset's `seeds` train every run once per "
            f"seed. Got {flag!r}."
        )
    return FLAG_TOKENS.get(flag, flag)


def known_contenders() -> dict[str, Contender]:
    """The library's contenders, then the pilot file's."""
    return {**CONTENDERS, **pilot_contenders()}


def get_contender(name: str) -> Contender:
    """The contender `name`: the library's (`CONTENDERS`) if it is one, else the pilot file's.

    Raises:
        ValueError: neither has it; the message lists both, or says that there is no pilot file.
    """
    if name in CONTENDERS:
        return CONTENDERS[name]
    pilots = pilot_contenders()
    if name in pilots:
        return pilots[name]
    path = pilots_path()
    if path.is_file():
        pilot_names = f"the pilot contenders of {path}: {list(pilots)}"
    else:
        pilot_names = f"no pilot file ({path} does not exist; {PILOTS_ENV} may name one)"
    raise ValueError(f"Unknown contender {name!r}. Library contenders: {list(CONTENDERS)}; {pilot_names}.")
