# CPU-scale Focal-CVAE for 120x160 RGB-D on a few cores (a reduced ACT-sized transformer, chunk 50); the
# cpu benchmark preset trains exactly this model. Every field not named here is FocalCVAEConfig's default.
#   lerobot-train --config_path=configs/policy/focal_cvae_cpu.yaml \
#     --dataset.repo_id=local/transfer_cube_rgbd --dataset.root=data/transfer_cube_rgbd
policy:
  type: focal_cvae
  device: cpu
  push_to_hub: false
  chunk_size: 50
  # Half-resolution depth (the default depth_downsample) through layer3 only: a 4x5 map, as many tokens
  # as RGB's at 120x160, at under a fifth of the RGB trunk's FLOPs.
  depth_backbone_stages: 3
  dim_model: 256
  dim_feedforward: 1024
  mfa_dim_feedforward: 512
  encoder_dim_feedforward: 512
  n_vae_encoder_layers: 2
  n_encoder_layers_without_mfa: 2
  optimizer_lr: 1.0e-4
  optimizer_lr_backbone: 1.0e-4
  use_amp: true  # bf16 autocast on the CPU (LeRobot's switch), as the cpu benchmark preset trains
steps: 4000
save_freq: 500
num_workers: 1
