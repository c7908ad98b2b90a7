# The smallest Focal-CVAE, for checking a pipeline end to end in seconds (its actions mean nothing); the
# smoke benchmark preset trains it. Every field not named here is FocalCVAEConfig's default.
#   lerobot-train --config_path=configs/policy/focal_cvae_smoke.yaml --steps=4 \
#     --dataset.repo_id=local/transfer_cube_rgbd --dataset.root=data/transfer_cube_rgbd
policy:
  type: focal_cvae
  device: cpu
  push_to_hub: false
  chunk_size: 10
  dim_model: 32
  n_heads: 4
  dim_feedforward: 64
  mfa_dim_feedforward: 64
  encoder_dim_feedforward: 64
  latent_dim: 8
  n_vae_encoder_layers: 1
  n_encoder_layers_without_mfa: 1
  optimizer_lr: 1.0e-4
  optimizer_lr_backbone: 1.0e-4
batch_size: 2
num_workers: 0
