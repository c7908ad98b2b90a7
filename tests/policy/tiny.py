"""Tiny Focal-CVAE configs and batches shared by the policy tests (CPU, seconds per test)."""

import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

STATE_DIM = 14
# A tiny focal_cvae for the CLI tests (`lerobot-train` / `lerobot-eval` subprocesses).
TINY_POLICY_FLAGS = [
    "--policy.type=focal_cvae",
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--policy.dim_model=32",
    "--policy.n_heads=4",
    "--policy.dim_feedforward=64",
    "--policy.mfa_dim_feedforward=64",
    "--policy.encoder_dim_feedforward=48",
    "--policy.proprio_hidden_dim=32",
    "--policy.latent_dim=8",
    "--policy.n_vae_encoder_layers=1",
    "--policy.chunk_size=8",
    "--policy.n_action_steps=8",
    "--policy.rpe_table_size=[3,4]",
]
IMAGE_HW = (96, 128)  # ResNet map 3 x 4; depth at half resolution gives 2 x 2


def make_features(*, cameras=("top",), depth=True, velocity=True, hw=IMAGE_HW, depth_hw=None):
    features = {"observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,))}
    if velocity:
        features["observation.velocity"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    for cam in cameras:
        features[f"observation.images.{cam}"] = PolicyFeature(FeatureType.VISUAL, (3, *hw))
        if depth:
            features[f"observation.images.{cam}_depth"] = PolicyFeature(
                FeatureType.VISUAL, (1, *(depth_hw or hw))
            )
    return features


def make_config(
    *, cameras=("top",), depth=True, velocity=True, depth_hw=None, **overrides
) -> FocalCVAEConfig:
    defaults = {
        "dim_model": 32,
        "n_heads": 4,
        "dim_feedforward": 64,
        "mfa_dim_feedforward": 64,
        "encoder_dim_feedforward": 48,
        "proprio_hidden_dim": 32,
        "latent_dim": 8,
        "track_modality_attention": True,
        "n_vae_encoder_layers": 2,
        "n_encoder_layers": 1,
        "n_encoder_layers_without_mfa": 2,
        "chunk_size": 10,
        "n_action_steps": 10,
        "rpe_table_size": (3, 4),
        "device": "cpu",
    }
    defaults.update(overrides)
    config = FocalCVAEConfig(**defaults)
    config.input_features = make_features(cameras=cameras, depth=depth, velocity=velocity, depth_hw=depth_hw)
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}
    return config


def make_batch(config: FocalCVAEConfig, batch_size: int = 2, *, seed: int = 0, with_action: bool = True):
    gen = torch.Generator().manual_seed(seed)
    batch = {}
    for key, ft in config.input_features.items():
        batch[key] = torch.randn(batch_size, *ft.shape, generator=gen)
    if with_action:
        batch["action"] = torch.randn(batch_size, config.chunk_size, STATE_DIM, generator=gen)
        pad = torch.zeros(batch_size, config.chunk_size, dtype=torch.bool)
        pad[0, -3:] = True  # the end of one episode
        batch["action_is_pad"] = pad
    return batch


def make_stats(
    config: FocalCVAEConfig, *, depth_mean: float, depth_std: float
) -> dict[str, dict[str, torch.Tensor]]:
    """Dataset statistics for `config`'s features: mean 0.5 / std 0.25 for RGB and proprioception, the
    given ones for every depth stream, mean 0 / std 1 for the action."""
    stats = {}
    for key, ft in config.input_features.items():
        shape = (ft.shape[0], 1, 1) if len(ft.shape) == 3 else ft.shape
        stats[key] = {"mean": torch.full(shape, 0.5), "std": torch.full(shape, 0.25)}
    for key in config.depth_features:
        stats[key] = {"mean": torch.full((1, 1, 1), depth_mean), "std": torch.full((1, 1, 1), depth_std)}
    stats["action"] = {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)}
    return stats
