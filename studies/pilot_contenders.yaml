# The benchmark's pilot contenders: variants run to choose focal_cvae's settings with the held-out signal
# (the cpu_pilot preset) and to check an augmentation against ACT given the same one. Training seeds are no
# contenders: a preset's `seeds` trains every run once per seed. The library's contenders (`CONTENDERS` in
# src/lerobot_focal/bench/contenders.py) are the ones the README's tables and the other presets use;
# `get_contender(name)` looks there first, then here. The study presets name it (`contenders_file` in
# studies/presets/*.yaml); LEROBOT_FOCAL_PILOTS names another.
#
# One entry per contender, keyed by its name, with the fields of `Contender`:
#   paper_row, policy_type (act | act_trainable_norm | focal_cvae), view (rgbd | rgb | depth_rgb): required
#   use_depth, use_mfa, use_saliency: focal_cvae switches, default true (ignored for ACT)
#   overrides: focal_cvae settings that differ from the preset's policy preset (configs/policy/), field -> value
#   extra_flags: further `lerobot-train` flags, each written out (`--name=value`; never `--seed`, which the
#                preset's `seeds` set) or a named token:
#     augmentation -> --dataset.image_transforms.enable=true (LeRobot's image augmentation: up to three of
#                     brightness, contrast, saturation, hue, sharpness and a small affine warp, +-5 degrees
#                     and +-5% shift, on colour frames only, so the warp also moves RGB against depth)
#     photometric  -> --dataset.image_transforms.tfs=<LeRobot's default transforms less the affine warp>:
#                     the colour frame stays aligned with the (never augmented) depth map and the actions
#   rivals: the contenders its rollouts are compared with, cell by cell (Fisher test in results.md)

# Variants of focal_cvae, the same everything else.
focal_cvae_all_sites:  # the preset's loss, saliency in all four attentions
  paper_row: Focal-CVAE, saliency everywhere
  policy_type: focal_cvae
  view: rgbd
  overrides:
    saliency_sites: [vae_encoder, encoder, decoder_self, decoder_cross]

focal_cvae_dense:  # the preset's loss, no saliency anywhere
  paper_row: Focal-CVAE, dense attention
  policy_type: focal_cvae
  view: rgbd
  use_saliency: false

# Saliency where the policy acts (SCS encoder, decoder self-attention) but not in the training-only CVAE
# encoder (its held-out error against the preset's: docs/benchmarks/log.md).
focal_cvae_dense_vae:
  paper_row: Focal-CVAE, dense CVAE encoder
  policy_type: focal_cvae
  view: rgbd
  overrides:
    saliency_sites: [encoder, decoder_self]

focal_cvae_mse:  # MSE, the preset's saliency sites
  paper_row: Focal-CVAE, MSE loss
  policy_type: focal_cvae
  view: rgbd
  overrides:
    reconstruction_loss: mse

focal_cvae_modality_dropout:  # the preset's settings plus modality dropout 0.2
  paper_row: Focal-CVAE, modality dropout 0.2
  policy_type: focal_cvae
  view: rgbd
  overrides:
    modality_dropout: 0.2

# Full-resolution depth through all four ResNet stages: as many depth tokens as RGB ones, at the RGB
# trunk's cost.
focal_cvae_depth_full:
  paper_row: Focal-CVAE, full-resolution 4-stage depth trunk
  policy_type: focal_cvae
  view: rgbd
  overrides:
    depth_downsample: 1
    depth_backbone_stages: 4

# The trunks' normalisation without pretrained weights (`backbone_norm`, default batch norm): group norm,
# and the frozen batch norm that LeRobot's ACT keeps, which with random statistics is the identity (no
# normalisation at all).
focal_cvae_group_norm:
  paper_row: Focal-CVAE, group-norm trunks
  policy_type: focal_cvae
  view: rgbd
  overrides:
    backbone_norm: group_norm

focal_cvae_no_norm:
  paper_row: Focal-CVAE, unnormalised trunks (ACT's)
  policy_type: focal_cvae
  view: rgbd
  overrides:
    backbone_norm: frozen_batch_norm

# LeRobot's image augmentation on the colour frames (depth maps are never augmented), and the same
# augmentation for ACT, so that a robustness comparison does not credit the policy with what the
# augmentation does.
focal_cvae_color_jitter:
  paper_row: Focal-CVAE, LeRobot's image augmentation on RGB
  policy_type: focal_cvae
  view: rgbd
  extra_flags: [augmentation]
  rivals: [act_color_jitter, act]

act_color_jitter:
  paper_row: ACT, LeRobot's image augmentation on RGB
  policy_type: act
  view: rgb
  extra_flags: [augmentation]

# The same augmentation less its affine warp.
focal_cvae_photometric:
  paper_row: Focal-CVAE, photometric augmentation on RGB
  policy_type: focal_cvae
  view: rgbd
  extra_flags: [augmentation, photometric]
  rivals: [act_photometric, act]

act_photometric:
  paper_row: ACT, photometric augmentation on RGB
  policy_type: act
  view: rgb
  extra_flags: [augmentation, photometric]

# The learning-speed screen's candidate fixes (the cpu_screen preset), each alone on the cpu preset's
# focal_cvae, then all together.
focal_cvae_depth_gate:  # (a) depth enters closed: tanh gates at 0 on its way into RGB and into the memory
  paper_row: Focal-CVAE, depth gated closed at init
  policy_type: focal_cvae
  view: rgbd
  overrides:
    depth_gate: true

focal_cvae_modality_embed:  # (b) a learned RGB / depth embedding on the memory's positions
  paper_row: Focal-CVAE, modality embedding
  policy_type: focal_cvae
  view: rgbd
  overrides:
    modality_embedding: true

focal_cvae_gate_embed:  # (a) + (b): the two fixes that did not cost rollouts alone on seeds 1000 and 2000
  paper_row: Focal-CVAE, depth gate + modality embedding
  policy_type: focal_cvae
  view: rgbd
  overrides:
    depth_gate: true
    modality_embedding: true

focal_cvae_gate_embed_valid_depth:  # (a) + (b) + (c): depth standardised over valid pixels, holes marked
  paper_row: Focal-CVAE, depth gate + modality embedding + valid-pixel depth
  policy_type: focal_cvae
  view: rgbd
  overrides:
    depth_gate: true
    modality_embedding: true
    depth_normalization: valid

focal_cvae_act_like:  # (f) on the paper's model: ACT's proprioception projection and final decoder norm
  paper_row: Focal-CVAE, ACT's proprioception projection and final decoder norm
  policy_type: focal_cvae
  view: rgbd
  overrides:
    proprio_projection: linear
    decoder_final_norm: true

focal_cvae_equal_encoder:  # (d) the SCS encoder of `baseline`'s size (2 layers, feed-forward 1024)
  paper_row: Focal-CVAE, encoder as without MFA
  policy_type: focal_cvae
  view: rgbd
  overrides:
    n_encoder_layers: 2
    encoder_dim_feedforward: 1024

focal_cvae_saliency_scs:  # (e) saliency only in the SCS encoder, where it runs at inference on many tokens
  paper_row: Focal-CVAE, saliency in the SCS encoder only
  policy_type: focal_cvae
  view: rgbd
  overrides:
    saliency_sites: [encoder]

focal_cvae_fixes:  # (a) + (b) + (d) + (e)
  paper_row: Focal-CVAE, depth gate + modality embedding + equal encoder + SCS saliency
  policy_type: focal_cvae
  view: rgbd
  overrides:
    depth_gate: true
    modality_embedding: true
    n_encoder_layers: 2
    encoder_dim_feedforward: 1024
    saliency_sites: [encoder]

baseline_act_like:  # (f) `baseline` made equal to LeRobot ACT where the shared code differs
  paper_row: baseline, ACT's proprioception projection and final decoder norm
  policy_type: focal_cvae
  view: rgbd
  use_depth: false
  use_mfa: false
  use_saliency: false
  overrides:
    proprio_projection: linear
    decoder_final_norm: true
