# Paper-scale Focal-CVAE (simulated ALOHA, 480x640 RGB-D, ResNet18, chunk 100), for a GPU: the defaults'
# widths with the paper's loss (MSE, eq. 5), saliency in all four attentions and ImageNet trunks (frozen
# batch norm, as ACT's, by `backbone_norm: auto`). Every field not named here is FocalCVAEConfig's default.
#   lerobot-train --config_path=configs/policy/focal_cvae_paper.yaml \
#     --dataset.repo_id=local/transfer_cube_rgbd --dataset.root=data/transfer_cube_rgbd_480x640
policy:
  type: focal_cvae
  device: cuda
  push_to_hub: false
  pretrained_backbone_weights: ResNet18_Weights.IMAGENET1K_V1
  saliency_sites: [vae_encoder, encoder, decoder_self, decoder_cross]  # the paper: encoder and decoder
  reconstruction_loss: mse
