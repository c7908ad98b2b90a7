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

Variants of `focal_cvae` for choosing its settings with the held-out signal (same everything else):
`focal_cvae_paper` (MSE, saliency in all four attentions: the paper read literally),
`focal_cvae_all_sites` (the preset's loss, saliency in all four), `focal_cvae_dense` (the preset's loss,
no saliency anywhere), `focal_cvae_dense_vae` (the preset's saliency sites less the CVAE encoder),
`focal_cvae_mse` (MSE, the preset's saliency sites), `focal_cvae_modality_dropout` (the preset's settings
plus modality dropout 0.2) and `focal_cvae_color_jitter` (LeRobot's `--dataset.image_transforms.enable=true`:
up to three of brightness, contrast, saturation, hue, sharpness and a small affine warp, +-5 degrees and
+-5% shift, on colour frames only, so the warp also moves RGB against depth; `act_color_jitter` is ACT with
the same augmentation; `focal_cvae_photometric` and `act_photometric` use the same transforms less the
affine warp). `act_seed2` and `focal_cvae_seed2` are `act` and `focal_cvae` with
another training seed.

How depth reaches ACT's 3-channel ResNet in `act_depth`: each depth map (mm) is clipped to
[DEPTH_RGB_NEAR_MM, DEPTH_RGB_FAR_MM], scaled linearly to 0-255 and repeated over three channels
(`lerobot_focal.envs.depth_codec`); invalid pixels are 0. The dataset view stores it as an ordinary colour
video under the depth key, the env renders it the same way (`--env.depth_as_rgb=true`), and ACT
normalises it with the dataset's mean/std like any camera.
"""

import json
from dataclasses import dataclass, field
from typing import Literal

from lerobot.transforms.transforms import ImageTransformsConfig

from lerobot_focal.bench.presets import BenchPreset, contender_of, same_demos_label

DatasetView = Literal["rgbd", "rgb", "depth_rgb"]
ALL_SALIENCY_SITES = ("vae_encoder", "encoder", "decoder_self", "decoder_cross")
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
    policy_type: Literal["act", "act_trainable_norm", "focal_cvae"]
    view: DatasetView
    # focal_cvae switches (ignored for ACT).
    use_depth: bool = True
    use_mfa: bool = True
    use_saliency: bool = True
    # focal_cvae settings that differ from the preset's (`ModelSize`): field name -> value.
    overrides: dict[str, object] = field(default_factory=dict)
    # Further `lerobot-train` flags of this variant (e.g. LeRobot's image augmentation).
    extra_flags: tuple[str, ...] = ()
    # The contender this one repeats with another training seed (results pool the replicates' curves).
    replicates: str | None = None
    # The contenders its rollouts are compared with, cell by cell (Fisher test in results.md).
    rivals: tuple[str, ...] = ()

    def policy_fields(self, preset: BenchPreset) -> dict[str, object]:
        """Config fields of this contender's policy: same widths, chunk, learning rate and device for
        every contender (also what `benchmarks/efficiency.py --preset` builds)."""
        size = preset.size
        fields: dict[str, object] = {
            "device": preset.device,
            "use_amp": preset.use_amp,
            "pretrained_backbone_weights": None,
            "dim_model": size.dim_model,
            "n_heads": size.n_heads,
            "dim_feedforward": size.dim_feedforward,
            "n_vae_encoder_layers": size.n_vae_encoder_layers,
            "latent_dim": size.latent_dim,
            "chunk_size": size.chunk_size,
            "n_action_steps": size.chunk_size,
            "optimizer_lr": preset.lr,
            "optimizer_lr_backbone": preset.lr,
            "vision_backbone": size.backbone,
        }
        if self.policy_type == "act":
            return {**fields, "n_encoder_layers": size.n_encoder_layers}
        if self.policy_type == "act_trainable_norm":  # its trunk norm follows focal_cvae's rule ("auto")
            return {**fields, "n_encoder_layers": size.n_encoder_layers, "backbone_norm": "auto"}
        return {
            **fields,
            "depth_backbone": size.backbone,
            "use_depth": self.use_depth,
            "use_mfa": self.use_mfa,
            "use_saliency": self.use_saliency,
            # Without MFA the encoder is ACT's, with ACT's layer count; with MFA one SCS layer.
            "n_encoder_layers_without_mfa": size.n_encoder_layers,
            "mfa_dim_feedforward": size.mfa_dim_feedforward,
            "encoder_dim_feedforward": size.encoder_dim_feedforward,
            "depth_downsample": size.depth_downsample,
            "depth_backbone_stages": size.depth_backbone_stages,
            **self.focal_settings(preset),
        }

    def train_flags(self, preset: BenchPreset) -> list[str]:
        """`lerobot-train` flags: the policy type and `policy_fields` as `--policy.*`, then extra flags."""
        return [
            f"--policy.type={self.policy_type}",
            "--policy.push_to_hub=false",
            *(f"--policy.{name}={_flag_value(value)}" for name, value in self.policy_fields(preset).items()),
            *self.extra_flags,
        ]

    def focal_settings(self, preset: BenchPreset) -> dict[str, object]:
        """Loss and saliency sites of this focal_cvae run: the preset's, then this variant's overrides."""
        size = preset.size
        settings = {"reconstruction_loss": size.reconstruction_loss, "saliency_sites": size.saliency_sites}
        return {**settings, **self.overrides}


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
        Contender(
            "focal_cvae_paper",
            "Focal-CVAE, paper settings",
            "focal_cvae",
            "rgbd",
            overrides={"reconstruction_loss": "mse", "saliency_sites": ALL_SALIENCY_SITES},
        ),
        Contender(
            "focal_cvae_all_sites",
            "Focal-CVAE, saliency everywhere",
            "focal_cvae",
            "rgbd",
            overrides={"saliency_sites": ALL_SALIENCY_SITES},
        ),
        Contender(
            "focal_cvae_dense", "Focal-CVAE, dense attention", "focal_cvae", "rgbd", use_saliency=False
        ),
        # Saliency where the policy acts (SCS encoder, decoder self-attention) but not in the training-only
        # CVAE encoder: 500-step diagnostic of 2026-12-15 (docs/benchmarks/log.md), held-out L1 0.153
        # against 0.172.
        Contender(
            "focal_cvae_dense_vae",
            "Focal-CVAE, dense CVAE encoder",
            "focal_cvae",
            "rgbd",
            overrides={"saliency_sites": ("encoder", "decoder_self")},
        ),
        Contender(
            "focal_cvae_mse",
            "Focal-CVAE, MSE loss",
            "focal_cvae",
            "rgbd",
            overrides={"reconstruction_loss": "mse"},
        ),
        Contender(
            "focal_cvae_modality_dropout",
            "Focal-CVAE, modality dropout 0.2",
            "focal_cvae",
            "rgbd",
            overrides={"modality_dropout": 0.2},
        ),
        # The cpu preset's earlier depth path: full-resolution depth through all four ResNet stages (as
        # many tokens as RGB too, at the RGB trunk's cost).
        Contender(
            "focal_cvae_depth_full",
            "Focal-CVAE, full-resolution 4-stage depth trunk",
            "focal_cvae",
            "rgbd",
            overrides={"depth_downsample": 1, "depth_backbone_stages": 4},
        ),
        # The trunks' normalisation without pretrained weights (`backbone_norm`, default batch norm):
        # group norm (the default until 2026-12-15, e2f489e), and the frozen batch norm that LeRobot's ACT
        # keeps, which with random statistics is the identity (no normalisation at all).
        Contender(
            "focal_cvae_group_norm",
            "Focal-CVAE, group-norm trunks",
            "focal_cvae",
            "rgbd",
            overrides={"backbone_norm": "group_norm"},
        ),
        Contender(
            "focal_cvae_no_norm",
            "Focal-CVAE, unnormalised trunks (ACT's)",
            "focal_cvae",
            "rgbd",
            overrides={"backbone_norm": "frozen_batch_norm"},
        ),
        # LeRobot's image augmentation (colour jitter, sharpness, a small affine warp) skips depth maps.
        Contender(
            "focal_cvae_color_jitter",
            "Focal-CVAE, LeRobot's image augmentation on RGB",
            "focal_cvae",
            "rgbd",
            extra_flags=(AUGMENTATION,),
            rivals=("act_color_jitter", "act"),
        ),
        # The same augmentation for ACT, so that a robustness comparison does not credit the policy with
        # what the augmentation does.
        Contender(
            "act_color_jitter",
            "ACT, LeRobot's image augmentation on RGB",
            "act",
            "rgb",
            extra_flags=(AUGMENTATION,),
        ),
        Contender(
            "focal_cvae_photometric",
            "Focal-CVAE, photometric augmentation on RGB",
            "focal_cvae",
            "rgbd",
            extra_flags=(AUGMENTATION, PHOTOMETRIC_TRANSFORMS),
            rivals=("act_photometric", "act"),
        ),
        Contender(
            "act_photometric",
            "ACT, photometric augmentation on RGB",
            "act",
            "rgb",
            extra_flags=(AUGMENTATION, PHOTOMETRIC_TRANSFORMS),
        ),
        # Second training seed of the two headline runs (`lerobot-train --seed`, which sets the initial
        # weights and the batch order; the runner's default is 1000): the seed-to-seed spread of the
        # held-out curve, against which a ratio between one run of each policy is read.
        Contender(
            "act_seed2",
            "ACT, training seed 2000",
            "act",
            "rgb",
            extra_flags=("--seed=2000",),
            replicates="act",
        ),
        Contender(
            "focal_cvae_seed2",
            "Focal-CVAE (ours), training seed 2000",
            "focal_cvae",
            "rgbd",
            extra_flags=("--seed=2000",),
            replicates="focal_cvae",
            rivals=("act_seed2",),
        ),
    )
}


def replicated_contender(label: str) -> str:
    """The run label with its contender replaced by the one it replicates ("focal_cvae_seed2@dim" ->
    "focal_cvae@dim"); labels of other contenders, known or not, are returned as they are."""
    contender = CONTENDERS.get(contender_of(label))
    if contender is None or contender.replicates is None:
        return label
    return same_demos_label(contender.replicates, label)


def get_contender(name: str) -> Contender:
    if name not in CONTENDERS:
        raise ValueError(f"Unknown contender {name!r}. Valid choices: {list(CONTENDERS)}.")
    return CONTENDERS[name]
