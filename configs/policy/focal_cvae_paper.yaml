# Paper-scale Focal-CVAE (simulated ALOHA, 480x640 RGB-D, ResNet18, chunk 100), for a GPU.
#   lerobot-train --config_path=configs/policy/focal_cvae_paper.yaml \
#     --dataset.repo_id=local/transfer_cube_rgbd --dataset.root=data/transfer_cube_rgbd_480x640
policy:
  type: focal_cvae
  device: cuda
  push_to_hub: false
  chunk_size: 100
  n_action_steps: 100
  vision_backbone: resnet18
  depth_backbone: resnet18
  pretrained_backbone_weights: ResNet18_Weights.IMAGENET1K_V1
  depth_downsample: 2
  backbone_norm: frozen_batch_norm  # ImageNet weights, as ACT
  dim_model: 512
  n_heads: 8
  dim_feedforward: 3200
  mfa_dim_feedforward: 1024
  encoder_dim_feedforward: 1024
  focal_downsample_factor: 2
  saliency_factor: 5.0
  saliency_sites: [vae_encoder, encoder, decoder_self, decoder_cross]  # the paper: encoder and decoder
  n_vae_encoder_layers: 4
  n_encoder_layers: 1
  n_decoder_layers: 1
  kl_weight: 10.0
  reconstruction_loss: mse
  optimizer_lr: 1.0e-5
  optimizer_lr_backbone: 1.0e-5
batch_size: 8
steps: 100000
save_freq: 20000
