"""Focal-CVAE policy (Shen, Huang, Song, section III): RGB-D fusion with mixed focal attention and a CVAE
whose encoder and decoder use saliency (top-u query) attention, with ACT-style action chunking.

`FocalCVAEPolicy` is the LeRobot glue (action queue, temporal ensembling, loss, optimiser groups, Hub
card); `FocalCVAE` is the network; the attention blocks live in `lerobot_focal.policy.layers`.
"""

import dataclasses
from collections import deque
from typing import NamedTuple

import einops
import torch
import torch.nn.functional as F  # noqa: N812
from huggingface_hub import ModelCard
from lerobot.policies.act.modeling_act import (
    ACTSinusoidalPositionEmbedding2d,
    ACTTemporalEnsembler,
    create_sinusoidal_pos_embedding,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_focal.constants import DEPTH_SUFFIX, OBS_VELOCITY, PAPER_CITATION
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.input_checks import (
    check_action_chunk,
    check_camera_frames,
    check_depth_matches_rgb,
    check_inputs,
    refuse_non_finite_actions,
    refuse_non_finite_loss,
)
from lerobot_focal.policy.layers.attention import DenseAttention, InnerAttention
from lerobot_focal.policy.layers.backbones import ResNetTrunk, weights_from_checkpoint
from lerobot_focal.policy.layers.gate import TanhGate
from lerobot_focal.policy.layers.mixed_focal_attention import FocalSpec, MixedFocalAttention
from lerobot_focal.policy.layers.saliency_attention import SaliencyAttention
from lerobot_focal.policy.layers.transformer import DecoderLayer, Encoder, EncoderLayer, LayerSpec
from lerobot_focal.policy.layers.valid_depth import ValidDepthNorm


class ModalityAttentionShare(NamedTuple):
    """Fraction of the decoder's cross-attention mass on RGB vs depth tokens (paper Fig. 5).

    Aggregated over heads, decoder layers and action queries; `rgb` and `depth` sum to 1 per sample.
    With saliency in the cross-attention the inactive (query, head) rows are exactly uniform over the
    memory, so the raw share is pulled towards `uniform_depth`; `depth_active` averages the active rows
    only. Compare either with `uniform_depth`, the share of a uniform row (depth tokens / visual tokens).
    """

    rgb: Tensor  # (B,)
    depth: Tensor  # (B,)
    depth_active: Tensor  # (B,) over active (query, head) rows only (= depth with dense attention)
    uniform_depth: float  # n_depth_tokens / n_visual_tokens


class FocalCVAEPolicy(PreTrainedPolicy):
    """LeRobot policy wrapper around `FocalCVAE` (type ``focal_cvae``)."""

    config_class = FocalCVAEConfig
    name = "focal_cvae"

    def __init__(self, config: FocalCVAEConfig, **kwargs):
        if not isinstance(config, FocalCVAEConfig):
            raise TypeError(
                f"FocalCVAEPolicy needs a FocalCVAEConfig (policy type 'focal_cvae'). Got a "
                f"{type(config).__name__} (type {getattr(config, 'type', None)!r}): this checkpoint belongs "
                "to another policy; load it with that policy's class or `--policy.path` alone."
            )
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = FocalCVAE(config)
        # (C, H, W) of every camera the network reads: the inference contract (the policy does not resize).
        self.camera_shapes = {
            key: tuple(config.input_features[key].shape)
            for key in (*self.model.rgb_keys, *self.model.depth_keys)
        }
        # (D,) of the state and, if trained with it, the velocity: present at every inference call.
        self.proprio_shapes = {
            key: tuple(config.input_features[key].shape)
            for key in (OBS_STATE, OBS_VELOCITY)
            if key in config.input_features
        }
        self.temporal_ensembler = (
            ACTTemporalEnsembler(config.temporal_ensemble_coeff, config.chunk_size)
            if config.temporal_ensemble_coeff is not None
            else None
        )
        self.last_modality_attention: ModalityAttentionShare | None = None
        self.reset()

    @classmethod
    def from_pretrained(cls, *args, **kwargs):
        """LeRobot's loader; the trunks' pretrained weights are not read again (the checkpoint has them)."""
        with weights_from_checkpoint():
            return super().from_pretrained(*args, **kwargs)

    def get_optim_params(self) -> list[dict]:
        """Three groups: fusion and transformer (`optimizer_lr`, the optimiser's own), RGB trunk
        (`optimizer_lr_backbone`), depth trunk (`optimizer_lr_depth_backbone`, else the RGB trunk's)."""
        config = self.config
        depth_lr = config.optimizer_lr_depth_backbone
        groups = {"rest": [], RGB_TRUNK: [], DEPTH_TRUNK: []}
        for name, p in self.named_parameters():
            if p.requires_grad:
                groups[next((t for t in (RGB_TRUNK, DEPTH_TRUNK) if name.startswith(t)), "rest")].append(p)
        return [
            {"params": groups["rest"]},
            {"params": groups[RGB_TRUNK], "lr": config.optimizer_lr_backbone},
            {
                "params": groups[DEPTH_TRUNK],
                "lr": config.optimizer_lr_backbone if depth_lr is None else depth_lr,
            },
        ]

    def reset(self) -> None:
        """Call whenever the environment is reset."""
        if self.temporal_ensembler is not None:
            self.temporal_ensembler.reset()
        self._action_queue = deque([], maxlen=self.config.n_action_steps)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """One action (B, action_dim) per call; the model runs when the queue is empty (or every step with
        temporal ensembling)."""
        self.eval()
        check_camera_frames(batch, self.camera_shapes)
        check_inputs(batch, self.proprio_shapes)
        if self.temporal_ensembler is not None:
            return self.temporal_ensembler.update(self._predict_checked(batch))
        if not self._action_queue:
            actions = self._predict_checked(batch)[:, : self.config.n_action_steps]
            self._action_queue.extend(actions.transpose(0, 1))  # queue of (B, action_dim)
        return self._action_queue.popleft()

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, chunk_size, action_dim) actions from normalised observations, with z = 0.

        Raises ValueError when a camera frame does not have the configured (C, H, W) (the policy does not
        resize), TypeError for a non-float frame, and RuntimeError instead of returning non-finite actions.
        """
        self.eval()
        check_camera_frames(batch, self.camera_shapes)
        check_inputs(batch, self.proprio_shapes)
        return self._predict_checked(batch)

    def _predict_checked(self, batch: dict[str, Tensor]) -> Tensor:
        """`predict_action_chunk` on frames `check_camera_frames` has already accepted."""
        out = self.model(batch, need_attention=self.config.track_modality_attention)
        refuse_non_finite_actions(out.actions, policy=self, batch=batch)
        self.last_modality_attention = out.modality_attention
        # float32 whatever the autocast dtype (a checkpoint trained with use_amp evaluates under
        # autocast in lerobot-eval, whose env step converts actions to numpy, which has no bfloat16).
        return out.actions.float()

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Training loss (eq. 6): kl_weight * KL(q(z | a, o) || N(0, I)) + reconstruction_weight * recon.

        The loss and its terms are computed in fp32 whatever the autocast dtype of the network. The terms
        LeRobot logs are fetched from the device in one copy, which also serves the finiteness check.

        Args:
            batch: the training batch (see `FocalCVAE.forward`).
            reduction: "mean" (a scalar) or "none": one loss per sample (B,), each the sample's own
                reconstruction error over its valid actions plus its KL term, for LeRobot's sample
                weighting (`lerobot-train --sample_weighting...`). Their mean over samples with equal
                numbers of valid actions is the "mean" loss.
        """
        if reduction not in ("mean", "none"):
            raise ValueError(f"`reduction` must be 'mean' or 'none'. Got {reduction!r}.")
        check_action_chunk(
            batch,
            action_key=ACTION,
            chunk_size=self.config.chunk_size,
            action_dim=self.config.action_feature.shape[0],
        )
        if self.training and self.config.modality_dropout > 0 and self.model.depth_keys:
            batch = self._drop_modalities(batch)
        out = self.model(batch)
        valid = ~batch["action_is_pad"].unsqueeze(-1)  # (B, S, 1)
        actions, target = out.actions.float(), batch[ACTION].float()
        if self.config.reconstruction_loss == "mse":
            err = F.mse_loss(actions, target, reduction="none")
        else:
            err = F.l1_loss(actions, target, reduction="none")
        err = err * valid
        if reduction == "none":
            # Per sample: its own valid entries (B,).
            recon = err.sum((1, 2)) / (valid.sum((1, 2)) * err.shape[-1]).clamp_min(1)
        else:
            recon = err.sum() / (valid.sum() * err.shape[-1]).clamp_min(1)
        terms = {f"{self.config.reconstruction_loss}_loss": recon.mean()}
        loss = self.config.reconstruction_weight * recon
        if out.mu is not None:
            # KL per sample summed over latent dims, averaged over the batch (Kingma & Welling, App. B).
            mu, log_sigma_x2 = out.mu.float(), out.log_sigma_x2.float()
            kld = (-0.5 * (1 + log_sigma_x2 - mu.pow(2) - log_sigma_x2.exp())).sum(-1)  # (B,)
            terms["kld_loss"] = kld.mean()
            loss = loss + self.config.kl_weight * (kld if reduction == "none" else kld.mean())
        # One device-to-host copy for the logged terms and the check (the loss is their weighted sum).
        values = torch.stack([t.detach() for t in terms.values()]).tolist()
        loss_dict = dict(zip(terms, values, strict=True))
        weights = {
            "reconstruction_weight": self.config.reconstruction_weight,
            "kl_weight": self.config.kl_weight,
        }
        refuse_non_finite_loss(loss_dict, weights=weights, policy=self, batch=batch)
        return loss, loss_dict

    def _drop_modalities(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Per sample: all RGB cameras (probability p) or all depth maps (p) become "no measurement",
        i.e. 0 after normalisation, never both; p = `modality_dropout`."""
        draw = torch.rand(batch[OBS_STATE].shape[0], device=batch[OBS_STATE].device)
        drop = {
            "rgb": draw < self.config.modality_dropout,
            "depth": (draw >= self.config.modality_dropout) & (draw < 2 * self.config.modality_dropout),
        }
        batch = dict(batch)
        for modality, keys in (("rgb", self.model.rgb_keys), ("depth", self.model.depth_keys)):
            keep = (~drop[modality]).to(batch[keys[0]].dtype)[:, None, None, None]  # (B, 1, 1, 1)
            for key in keys:
                batch[key] = batch[key] * keep
        return batch

    def generate_model_card(self, *args, **kwargs) -> ModelCard:
        """LeRobot's card, with what a Hub user of this checkpoint needs on top: the plugin to install,
        an RGB-D camera in the robot command, and one citation section (the paper, then LeRobot)."""
        card = super().generate_model_card(*args, **kwargs)
        # (name, height, width, has depth) per camera, as the policy was trained on them.
        cameras = [
            (key.removeprefix("observation.images."), *self.camera_shapes[key][1:], depth is not None)
            for key, depth in self.model.depth_of.items()
        ]
        lines = []
        for line in card.text.splitlines():
            if line.startswith(f"This is a **{self.config.type}** policy trained with"):
                lines += [CARD_INTRO, "", CARD_INSTALL]
            elif line.lstrip().startswith("--robot.cameras="):
                # A depth camera is a RealSense (LeRobot's RGB-D driver); an RGB-only one any OpenCV camera.
                # The frame rate is the recording's, which the policy does not know.
                specs = ", ".join(
                    (
                        f"{cam}: {{type: intelrealsense, serial_number_or_name: <serial_{cam}>, "
                        f"width: {width}, height: {height}, fps: <fps of the recording>, use_depth: true}}"
                        if depth
                        else f"{cam}: {{type: opencv, index_or_path: <index_or_path_{cam}>, width: {width}, "
                        f"height: {height}, fps: <fps of the recording>}}"
                    )
                    for cam, height, width, depth in cameras
                )
                lines.append(f'  --robot.cameras="{{ {specs} }}" \\')
            elif line.startswith("Replace the remaining `<...>` placeholders"):
                lines += [line, "", CARD_CAMERAS]
            elif line.startswith("## Citation"):
                break  # LeRobot's citation section is rewritten below, the paper first
            else:
                lines.append(line)
        card.text = "\n".join(lines).rstrip() + "\n\n" + CARD_CITATION
        return card


CARD_INTRO = (
    "**Focal-CVAE** (`focal_cvae`) is an RGB-D imitation-learning policy for bimanual manipulation: separate "
    "ResNets for colour and depth, mixed focal (deformable) attention that fuses the two modalities, and a "
    "CVAE whose encoder and decoder use saliency (top-u query) attention, with ACT-style action chunking "
    "(Shen, Huang and Song, *Efficient Bi-manipulation using RGBD Multi-model Fusion based on Attention "
    "Mechanism*, 2025; citation below)."
)
CARD_INSTALL = (
    "**Install the plugin before loading this checkpoint.** `focal_cvae` is not built into LeRobot: it comes "
    "from the `lerobot-focal` project, distribution `lerobot_policy_focal_cvae`, which LeRobot discovers "
    "by its name. Install it into the environment that has LeRobot (`pip install <lerobot-focal checkout "
    "or its git URL>`); without it, `--policy.path` fails with `Unknown policy name 'focal_cvae'`."
)
CARD_CAMERAS = (
    "This policy reads depth: each camera named above with `use_depth: true` must give a depth stream "
    "(`observation.images.<cam>_depth`, uint16 millimetres, 0 = no measurement), as LeRobot's RealSense "
    "driver records it, at the colour frame's size. The policy does not resize, so the frames must have the "
    "shapes in the Inputs table. Depth is assumed aligned with colour (in simulation both come from one "
    "viewpoint); LeRobot's RealSense driver does not align them, so keep the two lenses' offset small "
    "against the scene or align the depth frame before training."
)
CARD_CITATION = f"""## Citation

If you use this policy, please cite the Focal-CVAE paper and LeRobot:

```bibtex
{PAPER_CITATION}

@misc{{cadene2024lerobot,
    author = {{Cadene, Remi and Alibert, Simon and Soare, Alexander and Gallouedec, Quentin and Zouitine, Adil and Palma, Steven and Kooijmans, Pepijn and Aractingi, Michel and Shukor, Mustafa and Aubakirova, Dana and Russi, Martino and Capuano, Francesco and Pascal, Caroline and Choghari, Jade and Moss, Jess and Wolf, Thomas}},
    title = {{LeRobot: State-of-the-art Machine Learning for Real-World Robotics in Pytorch}},
    howpublished = "\\url{{https://github.com/huggingface/lerobot}}",
    year = {{2024}}
}}
```
"""


# Parameter-name prefixes of the two trunks (the optimiser's groups).
RGB_TRUNK = "model.vision.rgb_backbone."
DEPTH_TRUNK = "model.vision.depth_backbone."


def _inner_attention(config: FocalCVAEConfig, site: str) -> InnerAttention:
    """Saliency attention where `config.saliency_sites` lists `site`, else dense attention."""
    if config.saliency_at(site):
        return SaliencyAttention(saliency_factor=config.saliency_factor, dropout=config.dropout)
    return DenseAttention(dropout=config.dropout)


class VisualTokens(NamedTuple):
    tokens: Tensor  # (B, N, D) F_v
    pos: Tensor  # (1, N, D) 2-D sine positions of every token
    is_depth: Tensor  # (N,) bool on the CPU, True where a token comes from a depth map


class RGBDTokenizer(nn.Module):
    """Cameras -> visual tokens F_v: ResNet per modality, 1x1 projection, then MFA (or ACT's flattening).

    Every camera runs through the same modules; tokens of all cameras are concatenated (as in ACT).
    """

    def __init__(self, config: FocalCVAEConfig):
        super().__init__()
        self.use_depth = config.depth_enabled
        self.use_mfa = config.use_mfa
        self.depth_downsample = config.depth_downsample
        dim = config.dim_model

        def trunk(
            name: str, in_channels: int, norm: str, stages: int = 4, mask_channels: int = 0
        ) -> ResNetTrunk:
            return ResNetTrunk(
                name=name,
                in_channels=in_channels,
                weights=config.pretrained_backbone_weights,
                replace_final_stride_with_dilation=config.replace_final_stride_with_dilation,
                norm=norm,
                stages=stages,
                mask_channels=mask_channels,
            )

        self.rgb_backbone = trunk(config.vision_backbone, 3, config.trunk_norm)
        self.rgb_proj = nn.Conv2d(self.rgb_backbone.out_channels, dim, kernel_size=1)
        # Depth in mm with holes at 0 -> [depth standardised over valid pixels, validity mask].
        valid_depth = self.use_depth and config.depth_normalization == "valid"
        self.depth_norm = ValidDepthNorm() if valid_depth else None
        if self.use_depth:
            self.depth_backbone = trunk(
                config.depth_backbone,
                1,
                config.depth_trunk_norm,
                config.depth_backbone_stages,
                mask_channels=1 if valid_depth else 0,
            )
            self.depth_proj = nn.Conv2d(self.depth_backbone.out_channels, dim, kernel_size=1)
        self.pos_2d = ACTSinusoidalPositionEmbedding2d(dim // 2)
        if self.use_mfa:
            focal = FocalSpec(
                heads=config.n_heads,
                downsample_factor=config.focal_downsample_factor,
                offset_range_factor=config.focal_offset_range_factor,
                pconv_n_div=config.pconv_n_div,
                rpe_table_size=config.rpe_table_size,
                min_points=config.focal_min_points,
            )
            self.mfa = MixedFocalAttention(
                dim,
                focal=focal,
                dim_feedforward=config.mfa_dim_feedforward,
                dropout=config.dropout,
                use_depth=self.use_depth,
                gate_depth_into_rgb=config.depth_gate,
            )
        # The depth tokens' way into the memory, closed at init with `depth_gate`.
        self.depth_gate = TanhGate() if self.use_depth and config.depth_gate else None

    def forward(self, rgb_images: list[Tensor], depth_images: list[Tensor | None]) -> VisualTokens:
        """rgb_images: per camera (B, 3, H_c, W_c); depth_images: per camera its (B, 1, H_c, W_c) depth map
        from the preprocessor (normalised, or in mm with holes at 0 under `depth_normalization="valid"`),
        or None for an RGB-only camera (whose tokens skip the cross-modal attention)."""
        tokens, positions, is_depth = [], [], []
        for rgb, depth in zip(rgb_images, depth_images, strict=True):
            rgb_map = self.rgb_proj(self.rgb_backbone(rgb))  # (B, D, h, w)
            rgb_pos = self.pos_2d(rgb_map).to(rgb_map.dtype)  # (1, D, h, w)
            depth_map = depth_pos = None
            has_depth = self.use_depth and depth is not None
            if has_depth:
                if self.depth_norm is not None:
                    # At full resolution, so that the statistics are over valid pixels, not blends of
                    # readings and holes; area-downsampled, the mask becomes each cell's valid share.
                    depth = self.depth_norm(depth)  # (B, 2, H_c, W_c)
                if self.depth_downsample > 1:
                    depth = F.avg_pool2d(depth, self.depth_downsample, ceil_mode=True)
                depth_map = self.depth_proj(self.depth_backbone(depth))  # (B, D, h', w')
                depth_pos = self.pos_2d(depth_map).to(depth_map.dtype)
            maps = [(rgb_map, rgb_pos, False)] + ([(depth_map, depth_pos, True)] if has_depth else [])
            flat_pos = [einops.rearrange(p, "1 d h w -> 1 (h w) d") for _, p, _ in maps]
            if self.use_mfa:
                cam_tokens = self.mfa(
                    rgb_map,
                    depth_map,
                    rgb_pos=flat_pos[0].expand(rgb.shape[0], -1, -1),
                    depth_pos=flat_pos[1].expand(rgb.shape[0], -1, -1) if has_depth else None,
                )  # (B, hw + h'w', D)
            else:
                cam_tokens = torch.cat([einops.rearrange(m, "b d h w -> b (h w) d") for m, _, _ in maps], 1)
            if has_depth and self.depth_gate is not None:
                n_rgb = flat_pos[0].shape[1]
                cam_tokens = torch.cat([cam_tokens[:, :n_rgb], self.depth_gate(cam_tokens[:, n_rgb:])], 1)
            tokens.append(cam_tokens)
            positions.extend(flat_pos)
            for (_, _, depth_flag), p in zip(maps, flat_pos, strict=True):
                is_depth.append(torch.full((p.shape[1],), depth_flag, dtype=torch.bool))
        return VisualTokens(torch.cat(tokens, 1), torch.cat(positions, 1), torch.cat(is_depth))


class FocalCVAEOutput(NamedTuple):
    actions: Tensor  # (B, chunk_size, action_dim)
    mu: Tensor | None  # (B, latent_dim), training with the VAE only
    log_sigma_x2: Tensor | None  # (B, latent_dim), log(sigma^2)
    modality_attention: ModalityAttentionShare | None


class FocalCVAE(nn.Module):
    """The Focal-CVAE network.

    ```
     training only: posterior q(z | a_{t:t+k}, o_t)           observation o_t
    ┌──────────────────────────────────────┐   RGB (B,3,H,W)        depth (B,1,H,W)
    │ [CLS, state, a_t ... a_t+k]  (B,k+2,D)│        │                     │ area-downsample x depth_downsample
    │   + sine positions                    │   ResNet (RGB)          ResNet (1-ch depth)
    │ saliency self-attention x N_vae       │   1x1 conv -> D         1x1 conv -> D
    │   (CLS always active, pads masked)    │        │                     │
    │ CLS -> Linear -> (mu, log sigma^2)    │   ┌────▼─────────────────────▼─────────┐
    └───────────────┬──────────────────────┘   │ Mixed focal attention (per camera)  │
                    │ z ~ N(mu, sigma) (train) │  focal self-attn RGB | focal self-attn depth
                    │ z = 0          (infer)   │  RGB <-> depth focal cross-attn (+pos on Q,K)
                    ▼                          └────────────────┬────────────────────┘
       z -> Linear (B,1,D)    [state, velocity] -> MLP = F_p (B,1,D)   F_v (B,N,D)
                    └──────────────┬──────────────────┘───────────────────┘
                         memory [z, F_p, F_v] + positions
                         saliency encoder (SCS) x N_enc
                                   │
          action queries (B,k,D) ──► saliency decoder x N_dec (self + cross attention)
                                   │
                              Linear -> actions (B, k, action_dim)
    ```

    With `use_mfa=False` the ResNet tokens go straight into the encoder (ACT); with `use_saliency=False`
    every attention is dense; with depth off the depth branch and the cross-attention are absent. With
    `depth_normalization="valid"` the depth trunk reads two channels, the depth standardised over its
    valid pixels (`ValidDepthNorm`, before the downsampling) and the validity mask.
    """

    def __init__(self, config: FocalCVAEConfig):
        super().__init__()
        self.config = config
        dim = config.dim_model
        self.rgb_keys = list(config.rgb_features)
        # Per RGB camera its depth stream, or None for an RGB-only camera (or with depth off).
        self.depth_of = {
            k: f"{k}{DEPTH_SUFFIX}"
            if config.depth_enabled and f"{k}{DEPTH_SUFFIX}" in config.depth_features
            else None
            for k in self.rgb_keys
        }
        self.depth_keys = [d for d in self.depth_of.values() if d is not None]
        self.use_velocity = config.velocity_feature is not None
        state_dim = config.robot_state_feature.shape[0]
        action_dim = config.action_feature.shape[0]
        proprio_dim = state_dim + (config.velocity_feature.shape[0] if self.use_velocity else 0)

        layer_spec = LayerSpec(
            heads=config.n_heads,
            dim_feedforward=config.dim_feedforward,
            activation=config.feedforward_activation,
            dropout=config.dropout,
            pre_norm=config.pre_norm,
        )

        def encoder(num_layers: int, dim_feedforward: int, site: str) -> Encoder:
            spec = dataclasses.replace(layer_spec, dim_feedforward=dim_feedforward)
            layers = [
                EncoderLayer(dim, attention=_inner_attention(config, site), spec=spec)
                for _ in range(num_layers)
            ]
            return Encoder(layers, dim=dim, pre_norm=config.pre_norm)

        # CVAE posterior over [CLS, state, action chunk].
        if config.use_vae:
            self.vae_encoder = encoder(config.n_vae_encoder_layers, config.dim_feedforward, "vae_encoder")
            self.vae_cls_embed = nn.Parameter(torch.zeros(1, 1, dim))
            self.vae_state_proj = nn.Linear(state_dim, dim)
            self.vae_action_proj = nn.Linear(action_dim, dim)
            self.vae_latent_proj = nn.Linear(dim, 2 * config.latent_dim)
            self.register_buffer(
                "vae_pos", create_sinusoidal_pos_embedding(config.chunk_size + 2, dim).unsqueeze(0)
            )  # (1, k+2, D)

        self.vision = RGBDTokenizer(config)
        self.proprio_mlp = (
            nn.Sequential(
                nn.Linear(proprio_dim, config.proprio_hidden_dim),
                nn.ReLU(),
                nn.Linear(config.proprio_hidden_dim, dim),
            )
            if config.proprio_projection == "mlp"
            else nn.Linear(proprio_dim, dim)
        )
        self.latent_proj = nn.Linear(config.latent_dim, dim)
        self.memory_1d_pos = nn.Parameter(torch.zeros(1, 2, dim))  # positions of [z, F_p]
        # Rows: RGB, depth; added to the visual tokens' positions with `modality_embedding`.
        self.modality_embed = nn.Parameter(torch.zeros(2, dim)) if config.modality_embedding else None
        self.encoder = encoder(config.num_encoder_layers, config.encoder_feedforward_width, "encoder")
        self.decoder_layers = nn.ModuleList(
            DecoderLayer(
                dim,
                self_attention=_inner_attention(config, "decoder_self"),
                cross_attention=_inner_attention(config, "decoder_cross"),
                spec=layer_spec,
            )
            for _ in range(config.n_decoder_layers)
        )
        self.decoder_norm = (
            nn.LayerNorm(dim) if config.pre_norm or config.decoder_final_norm else nn.Identity()
        )
        self.query_pos = nn.Parameter(torch.zeros(1, config.chunk_size, dim))
        self.action_head = nn.Linear(dim, action_dim)
        self._reset_parameters()

    def _reset_parameters(self) -> None:
        """Xavier-uniform transformer weights as in ACT; learned embeddings ~ N(0, 1) like nn.Embedding."""
        modules = [self.encoder, self.decoder_layers] + ([self.vae_encoder] if self.config.use_vae else [])
        for module in modules:
            for p in module.parameters():
                if p.dim() > 1:
                    nn.init.xavier_uniform_(p)
        for p in (self.query_pos, self.memory_1d_pos) + (
            (self.vae_cls_embed,) if self.config.use_vae else ()
        ):
            nn.init.normal_(p)
        if self.modality_embed is not None:
            # Small against the unit-scale sine positions, like BERT's token-type embeddings.
            nn.init.normal_(self.modality_embed, std=0.02)

    def _posterior(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """(mu, log sigma^2), each (B, latent_dim), from [CLS, state, actions]."""
        batch_size = batch[OBS_STATE].shape[0]
        tokens = torch.cat(
            [
                self.vae_cls_embed.expand(batch_size, -1, -1),
                self.vae_state_proj(batch[OBS_STATE]).unsqueeze(1),
                self.vae_action_proj(batch[ACTION]),
            ],
            dim=1,
        )  # (B, k+2, D)
        not_pad = torch.zeros(batch_size, 2, dtype=torch.bool, device=tokens.device)
        key_padding_mask = torch.cat([not_pad, batch["action_is_pad"]], dim=1)  # (B, k+2)
        # The CLS token (position 0) produces z: always attended fully.
        out = self.vae_encoder(tokens, pos=self.vae_pos, key_padding_mask=key_padding_mask, always_active=1)
        params = self.vae_latent_proj(out[:, 0])  # (B, 2 * latent_dim)
        return params.chunk(2, dim=-1)

    def forward(self, batch: dict[str, Tensor], *, need_attention: bool = False) -> FocalCVAEOutput:
        """Batch keys: `observation.images.<cam>` (B,3,H,W), `observation.images.<cam>_depth` (B,1,H,W)
        when depth is on, `observation.state` (B,S), `observation.velocity` (B,S) if configured, and in
        training `action` (B,k,A) with `action_is_pad` (B,k)."""
        check_depth_matches_rgb(batch, self.depth_of)
        state = batch[OBS_STATE]
        batch_size = state.shape[0]
        if self.config.use_vae and self.training:
            mu, log_sigma_x2 = self._posterior(batch)
            latent = mu + (0.5 * log_sigma_x2).exp() * torch.randn_like(mu)  # reparameterisation
        else:
            mu = log_sigma_x2 = None
            latent = state.new_zeros(batch_size, self.config.latent_dim)

        proprio = torch.cat([state, batch[OBS_VELOCITY]], -1) if self.use_velocity else state
        visual = self.vision(
            [batch[k] for k in self.rgb_keys],
            [batch[d] if d is not None else None for d in self.depth_of.values()],
        )
        memory = torch.cat(
            [self.latent_proj(latent).unsqueeze(1), self.proprio_mlp(proprio).unsqueeze(1), visual.tokens], 1
        )  # (B, 2 + N, D)
        # Concatenated as (L, D) rows, so memory_1d_pos gets a gradient with its own strides: a slice of a
        # (1, 2 + N, D) gradient keeps stride (2 + N) * D on the size-1 axis, which DDP's buckets warn about.
        visual_pos = visual.pos[0]  # (N, D)
        if self.modality_embed is not None:
            modality = visual.is_depth.long().to(visual_pos.device)  # (N,): 0 RGB, 1 depth
            visual_pos = visual_pos + self.modality_embed.index_select(0, modality).to(visual_pos.dtype)
        memory_pos = torch.cat([self.memory_1d_pos[0], visual_pos]).unsqueeze(0)  # (1, 2 + N, D)
        # z and F_p (positions 0, 1) condition every action: never replace them by the mean of V.
        memory = self.encoder(memory, pos=memory_pos, always_active=2)

        x = memory.new_zeros(batch_size, self.config.chunk_size, self.config.dim_model)
        cross_weights, cross_active = [], []
        for layer in self.decoder_layers:
            x, weights, active = layer(
                x, memory, query_pos=self.query_pos, memory_pos=memory_pos, need_weights=need_attention
            )
            cross_weights.append(weights)
            cross_active.append(active)
        actions = self.action_head(self.decoder_norm(x))
        share = self._modality_share(cross_weights, cross_active, visual.is_depth) if need_attention else None
        return FocalCVAEOutput(actions, mu, log_sigma_x2, share)

    @staticmethod
    def _modality_share(
        cross_weights: list[Tensor], cross_active: list[Tensor | None], is_depth: Tensor
    ) -> ModalityAttentionShare | None:
        """Mass of the cross-attention on depth vs RGB tokens; memory = [z, F_p, F_v]."""
        n_depth = int(is_depth.sum())  # is_depth lives on the CPU: no device sync
        if n_depth == 0:
            return None
        weights = torch.stack(cross_weights)  # (layers, B, h, k, 2 + N)
        visual = weights[..., 2:]
        # Token indices on the host, then gathered on the device (a boolean mask index would sync).
        depth_idx, rgb_idx = (idx.nonzero()[:, 0].to(weights.device) for idx in (is_depth, ~is_depth))
        depth_mass = visual.index_select(-1, depth_idx).sum(-1)
        rgb_mass = visual.index_select(-1, rgb_idx).sum(-1)
        row_share = depth_mass / (depth_mass + rgb_mass).clamp_min(torch.finfo(weights.dtype).tiny)
        depth_share = einops.reduce(row_share, "n b h k -> b", "mean")
        if any(a is None for a in cross_active):  # dense attention: every row is active
            depth_active = depth_share
        else:
            active = torch.stack(cross_active).to(row_share.dtype)  # (layers, B, h, k)
            depth_active = einops.reduce(row_share * active, "n b h k -> b", "sum") / einops.reduce(
                active, "n b h k -> b", "sum"
            ).clamp_min(1)
        uniform = n_depth / is_depth.numel()
        return ModalityAttentionShare(
            rgb=1 - depth_share, depth=depth_share, depth_active=depth_active, uniform_depth=uniform
        )
