# CPU-scale Focal-CVAE for 120x160 RGB-D on a few cores (a reduced ACT-sized transformer, chunk 50).
# The policy fields equal the cpu benchmark preset's focal_cvae flags (tests/bench/test_contenders.py).
#   lerobot-train --config_path=configs/policy/focal_cvae_cpu.yaml \
#     --dataset.repo_id=local/transfer_cube_rgbd --dataset.root=data/transfer_cube_rgbd
policy:
  type: focal_cvae
  device: cpu
  push_to_hub: false
  chunk_size: 50
  n_action_steps: 50
  vision_backbone: resnet18
  depth_backbone: resnet18
  pretrained_backbone_weights: null
  depth_downsample: 2  # half-resolution depth through layer3 only: a 4x5 map, as RGB's at 120x160
  depth_backbone_stages: 3
  backbone_norm: auto  # batch norm: the trunks train from scratch
  dim_model: 256
  n_heads: 8
  dim_feedforward: 1024
  mfa_dim_feedforward: 512
  encoder_dim_feedforward: 512
  focal_downsample_factor: 2
  focal_min_points: 16  # the 4x5 maps are sampled at r = 1
  saliency_factor: 5.0
  saliency_sites: [vae_encoder, encoder, decoder_self]
  n_vae_encoder_layers: 2
  n_encoder_layers: 1
  n_encoder_layers_without_mfa: 2
  n_decoder_layers: 1
  kl_weight: 10.0
  reconstruction_loss: l1
  optimizer_lr: 1.0e-4
  optimizer_lr_backbone: 1.0e-4
  use_amp: true  # bf16 autocast on the CPU (LeRobot's switch), as the cpu benchmark preset trains
batch_size: 8
steps: 4000
save_freq: 500
num_workers: 1
