"""Configuration of the Focal-CVAE policy (Shen, Huang, Song: "Efficient Bi-manipulation using RGBD
Multi-model Fusion based on Attention Mechanism", section III).

Registered with LeRobot as policy type ``focal_cvae``. This module imports nothing heavy, so LeRobot can
import it while it parses the command line.
"""

import logging
import math
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.utils.constants import OBS_STATE

from lerobot_focal.constants import (
    DEPTH_SUFFIX,
    MIN_VALID_DEPTH_MM,
    OBS_VELOCITY,
    RESNET_NAMES,
    RESNET_STAGES,
)
from lerobot_focal.cpu_features import emulated_bf16_warning

# Attentions that saliency attention may replace (`saliency_sites`).
SALIENCY_SITES = ("vae_encoder", "encoder", "decoder_self", "decoder_cross")
BACKBONE_NORMS = ("auto", "frozen_batch_norm", "batch_norm", "group_norm")
PROPRIO_PROJECTIONS = ("mlp", "linear")
DEPTH_NORMALIZATIONS = ("dataset", "valid")
# Depth units a dataset may record, and their size in mm (the unit everything after the preprocessor uses).
DEPTH_UNITS = {"mm": 1.0, "m": 1000.0}

logger = logging.getLogger(__name__)


def resolve_trunk_norm(backbone_norm: str, pretrained_backbone_weights: str | None) -> str:
    """The trunk norm `backbone_norm` means: "auto" is frozen batch norm with pretrained weights (it keeps
    their statistics, as LeRobot's ACT does) and trainable batch norm without them (a frozen batch norm
    with random statistics is the identity: no normalisation at all). Every policy of this plugin that
    builds a ResNet trunk resolves its norm here, so that their trunks are normalised alike."""
    if backbone_norm not in BACKBONE_NORMS:
        raise ValueError(f"`backbone_norm` must be one of {list(BACKBONE_NORMS)}. Got {backbone_norm!r}.")
    if backbone_norm != "auto":
        return backbone_norm
    return "frozen_batch_norm" if pretrained_backbone_weights else "batch_norm"


@PreTrainedConfig.register_subclass("focal_cvae")
@dataclass
class FocalCVAEConfig(PreTrainedConfig):
    """Configuration of `FocalCVAEPolicy`.

    Inputs follow LeRobot's conventions: every camera ``observation.images.<cam>`` (RGB) may have a sibling
    ``observation.images.<cam>_depth`` (1 x H x W, in the unit the dataset records, 0 or non-finite = no
    measurement). A rig may mix RGB-D and RGB-only cameras (e.g. an RGB-D front camera and RGB wrist
    cameras), and cameras may differ in size: an RGB-D camera's tokens come from mixed focal attention
    (focal self-attention per modality, then RGB <-> depth focal cross-attention), an RGB-only camera's
    from focal self-attention alone, and all of them join the encoder's memory. ``observation.state``
    holds joint positions and the optional ``observation.velocity`` joint velocities; ``action`` is the
    only output.

    Defaults follow the paper's simulated ALOHA setting (ACT-sized transformer: width 512, 8 heads, chunk
    100; ResNet18 trunks) except, in one place, these fields, each explained at its definition:
    `reconstruction_loss="l1"` (the paper: MSE, eq. 5); `saliency_sites` without the decoder
    cross-attention (the paper: "in the encoder and the decoder"); `depth_downsample=2` (the paper: depth
    at full resolution); `n_encoder_layers=1` and `encoder_dim_feedforward=1024` for the SCS encoder after
    MFA (the paper gives neither); `pretrained_backbone_weights=None` with `backbone_norm="auto"`, i.e.
    trainable batch norm (the paper fine-tunes ImageNet weights, as ACT does). The paper preset
    `configs/policy/focal_cvae_paper.yaml` sets the paper's loss, sites and weights.

    The three ablation switches of the paper's Tables 5-6 are `use_depth`, `use_mfa` and `use_saliency`.
    With all three off the network is ACT's architecture (ResNet tokens and [z, proprioception] through a
    dense post-norm transformer) but not LeRobot's ACT: its decoder has no final LayerNorm under post-norm
    (LeRobot's `ACTDecoder` always applies one), proprioception goes through an MLP over [state, velocity]
    (ACT: one linear layer on the state), the trunk's norm follows `backbone_norm`, and the CVAE encoder's
    learned embeddings are initialised N(0, 1). LeRobot's ACT itself is policy type `act`, and
    `act_trainable_norm` is it with this policy's trunk norm.
    """

    # Input / output structure.
    n_obs_steps: int = 1
    # k in a_{t:t+k}: number of future actions predicted per call.
    chunk_size: int = 100
    # Actions executed from each predicted chunk before the policy is queried again; None: all of them
    # (chunk_size), so that `--policy.chunk_size` alone gives a consistent policy.
    n_action_steps: int | None = None

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    # Ablation switches (paper Tables 5-6).
    # None: use depth when the dataset has `<cam>_depth` streams, else run RGB-only (logged). True: require
    # depth (error without it). False: ignore depth even if present.
    use_depth: bool | None = None
    # Mixed focal attention (III.B) for the visual tokens; False = ACT-style flattened backbone tokens
    # that only go through the dense (or saliency) transformer encoder.
    use_mfa: bool = True
    # Saliency attention (III.C, eq. 3) in the CVAE encoder and decoder; False = dense attention.
    use_saliency: bool = True
    # Where saliency attention replaces dense attention when `use_saliency` is on, among SALIENCY_SITES:
    # the CVAE posterior encoder, the SCS encoder over [z, F_p, F_v], the decoder's self-attention over
    # the action queries and its cross-attention to the memory. The paper says "in the encoder and the
    # decoder" without naming sub-attentions; the paper preset lists all four. The default leaves out the
    # decoder cross-attention, the only place where action queries read the scene (at chunk 50, 30 of
    # the 50 queries of every head would get one mean of the memory); docs/benchmarks/log.md has the
    # held-out measurement behind the choice.
    saliency_sites: tuple[str, ...] = ("vae_encoder", "encoder", "decoder_self")

    # The RGB trunk, a torchvision ResNet: resnet18, resnet34 or resnet50.
    vision_backbone: str = "resnet18"
    # The depth trunk, a separate ResNet of those with a 1-channel stem.
    depth_backbone: str = "resnet18"
    # Pretrained weights of both trunks: a torchvision weights name (e.g. "ResNet18_Weights.IMAGENET1K_V1",
    # LeRobot ACT's default; downloaded once into the torch hub cache) or a local file holding a
    # torchvision ResNet state dict (.pt, .pth, .bin or .safetensors; no network needed). With weights,
    # the depth trunk loads them too and its 1-channel stem starts as their stem's RGB filters summed
    # over colour. None = random init of both trunks, nothing needs the network, and the depth stem is
    # initialised as torchvision initialises a ResNet conv (Kaiming normal), nothing summed. Loading a
    # trained checkpoint never reads the weights again.
    pretrained_backbone_weights: str | None = None
    # Dilate the trunks' last stage instead of striding it (stride 16, resnet50 only), as ACT's option.
    replace_final_stride_with_dilation: bool = False
    # Normalisation layers of both ResNet trunks, one of BACKBONE_NORMS. "auto": frozen batch norm with
    # pretrained weights (ACT's choice, it keeps ImageNet statistics), batch norm without them - a frozen
    # batch norm with random statistics is the identity, so a trunk trained from scratch would have no
    # normalisation at all. Batch norm rather than group norm because it gave the lower held-out action
    # error on the cpu preset's data (docs/benchmarks/log.md).
    backbone_norm: str = "auto"
    # The depth trunk's norm, one of BACKBONE_NORMS, or None for `backbone_norm`'s. With ImageNet weights
    # "batch_norm" lets the depth trunk learn statistics of depth maps instead of keeping ImageNet's
    # colour statistics (what "auto" = frozen batch norm keeps).
    depth_backbone_norm: str | None = None
    # Integer factor by which depth maps are area-downsampled before the depth ResNet. Depth is smooth
    # (geometry, no texture), so half resolution keeps the object shapes while the depth trunk costs a
    # quarter; the focal cross-attention handles the smaller depth map. 1 = full resolution.
    depth_downsample: int = 2
    # Residual stages of the depth trunk: 4 (up to layer4, like the RGB trunk) or 3 (up to layer3:
    # stride 16, 256 channels for resnet18, 2.8 M instead of 11.2 M weights). With depth_downsample=2,
    # 3 stages give the depth map the RGB map's size (H / 32) at under a fifth of the RGB trunk's FLOPs.
    depth_backbone_stages: int = 4
    # The unit of the dataset's depth streams (and of the depth a robot hands the policy): "mm" (LeRobot's
    # RealSense recordings, uint16) or "m" (a pyrealsense2 depth scale, some sim envs). The preprocessor
    # converts "m" to mm, the dataset statistics with it, so that everything after it is in mm.
    depth_unit: str = "mm"
    # Depth readings at or below this value (mm) or non-finite mean "no measurement": holes, imputed as
    # `depth_normalization` says. Sensors write 0, which LeRobot's depth-video quantiser stores as its
    # depth_min of 0.01 m, hence 10 mm.
    depth_min_valid: float = MIN_VALID_DEPTH_MM
    # Readings above this (mm) are no measurement either: float overflow or sensor error codes,
    # which normalised would overflow the depth trunk. 1e6 mm = 1 km; uint16's 65535 stays valid.
    depth_max_valid: float = 1e6
    # How depth is standardised, one of DEPTH_NORMALIZATIONS. "dataset": with the dataset statistics'
    # mean and std, which count holes as distances, and holes imputed with that mean (0 once
    # normalised). "valid" (not in the paper): the preprocessor leaves depth in mm with holes at 0, and
    # the network standardises it with the mean and std of valid pixels, accumulated over training
    # batches and saved with the checkpoint; holes are 0 and a second channel into the depth trunk,
    # the validity mask, marks them (its stem filters start at zero), so that a hole is neither a
    # distance nor pulls the statistics.
    depth_normalization: str = "dataset"

    # Token width of every transformer block, MFA included (ACT: 512).
    dim_model: int = 512
    # Attention heads of every attention, focal ones included; must divide dim_model.
    n_heads: int = 8
    # Hidden width of the feed-forward networks of the CVAE encoder, the decoder and the encoder without
    # MFA (ACT: 3200).
    dim_feedforward: int = 3200
    # Feed-forward activation: "relu", "gelu" or "glu" (ACT's get_activation_fn).
    feedforward_activation: str = "relu"
    # LayerNorm before each sublayer instead of after the residual sum (ACT's default: after).
    pre_norm: bool = False
    # Dropout on attention weights, residual branches and inside the feed-forward networks.
    dropout: float = 0.1

    # Mixed focal attention (III.B).
    # r: the reference grid has ceil(H/r) x ceil(W/r) points per feature map (eq. 1).
    focal_downsample_factor: int = 2
    # Small maps keep enough sampling points: r is lowered (down to 1) until the grid has at least this
    # many points or covers the whole map. At 120x160 the ResNet map is 4x5 and r = 2 would leave 2x3 =
    # 6 points for 20 queries; at 480x640 (15x20) r = 2 gives 8x10 = 80 and is kept.
    focal_min_points: int = 16
    # Offsets are bounded to +- offset_range_factor grid cells (tanh), as in DAT.
    focal_offset_range_factor: float = 2.0
    # PConv convolves dim_model // pconv_n_div channels of the query map (FasterNet).
    pconv_n_div: int = 4
    # Feed-forward width inside the MFA blocks.
    mfa_dim_feedforward: int = 1024
    # Size (H, W) of the feature map the relative-position bias table is laid out for; other sizes are
    # interpolated. None: the RGB trunk's map of the input frames, set by `validate_features()` to
    # (ceil(H / s), ceil(W / s)) with the trunk's stride s = 32 (16 with
    # `replace_final_stride_with_dilation`), e.g. (15, 20) for 480 x 640 frames and (4, 5) for 120 x 160.
    rpe_table_size: tuple[int, int] | None = None

    # Depth that enters closed (not in the paper): a learned gate tanh(alpha), alpha = 0 at init, scales
    # every path by which depth reaches the actions: the RGB <- depth cross-attention's residual in MFA
    # and the depth tokens of the transformer's memory. At step 0 the network is then an RGB policy, and
    # depth opens as far as the loss asks (Flamingo's gated cross-attention). False: depth is fused at
    # full strength from step 0, as the paper describes.
    depth_gate: bool = False
    # A learned embedding per modality (RGB, depth) added to the memory tokens' 2-D sine positions (not
    # in the paper), so that the encoder and decoder can tell an RGB token from the depth token at the
    # same place; False: both get the same position embedding.
    modality_embedding: bool = False

    # Saliency attention (III.C): u = saliency_factor * ceil(ln L_Q) queries get full attention.
    saliency_factor: float = 5.0

    # CVAE. The encoder q(z | a_{t:t+k}, o_t) reads [CLS, state, action chunk]; z = 0 at inference.
    use_vae: bool = True
    # Size of the latent z (ACT: 32).
    latent_dim: int = 32
    # Layers of the CVAE posterior encoder over [CLS, state, action chunk] (ACT: 4).
    n_vae_encoder_layers: int = 4
    # Layers of the saliency encoder over [z, F_p, F_v] (the paper's SCS block). With MFA on, the visual
    # tokens were already refined by focal self- and cross-attention, so one layer suffices; the ACT
    # baseline (use_mfa=False) uses ACT's 4 (`n_encoder_layers_without_mfa`).
    n_encoder_layers: int = 1
    # Layers of that encoder with `use_mfa=False` (ACT's 4).
    n_encoder_layers_without_mfa: int = 4
    # Feed-forward width of that SCS encoder when MFA is on (its tokens have had two MFA blocks already);
    # without MFA the encoder is ACT's and uses `dim_feedforward`. 1024 keeps the whole policy at under
    # half the FLOPs of ACT + depth (studies/efficiency.py).
    encoder_dim_feedforward: int = 1024
    # ACT's reference code only ever used its first decoder layer; we match it.
    n_decoder_layers: int = 1
    # Width of the proprioception MLP that maps [joint positions, joint velocities] to F_p.
    proprio_hidden_dim: int = 512
    # How [joint positions, joint velocities] become F_p: "mlp" (Linear -> ReLU -> Linear, of width
    # `proprio_hidden_dim`) or "linear" (one Linear layer, as LeRobot's ACT projects its state).
    proprio_projection: str = "mlp"
    # A LayerNorm on the decoder's output before the action head also under post-norm, as LeRobot's
    # `ACTDecoder` always applies one (with pre_norm it is applied anyway).
    decoder_final_norm: bool = False

    # Loss (eq. 4-6): kl_weight * KL + reconstruction_weight * reconstruction, padded actions excluded.
    kl_weight: float = 10.0
    # Weight of the reconstruction term.
    reconstruction_weight: float = 1.0
    # Reconstruction loss, "l1" or "mse". "l1" (ACT's) by default: it gave a lower held-out action error
    # than the paper's "mse" on the cpu preset's data (docs/benchmarks/log.md); the paper preset sets "mse".
    reconstruction_loss: str = "l1"
    # Training only: probability, per sample, that a whole modality (all RGB cameras, or all depth
    # maps) is replaced by "no measurement" (0 after normalisation); never both at once. Makes the
    # policy use depth when colour alone would do. 0 = off (the paper).
    modality_dropout: float = 0.0

    # Inference. Exponential weight of ACT's temporal ensembling (0.01 in ACT); None = off. Needs
    # n_action_steps == 1.
    temporal_ensemble_coeff: float | None = None
    # Record the decoder's cross-attention share on depth vs RGB tokens after every inference call
    # (paper Fig. 5); read it from `FocalCVAEPolicy.last_modality_attention`. Outputs are unchanged, but
    # every attention then builds its full weight matrix (the slow path), so it is off unless measured.
    track_modality_attention: bool = False

    # Training preset. Three parameter groups, each with its learning rate: the fusion and transformer
    # (`optimizer_lr`), the RGB trunk (`optimizer_lr_backbone`, as ACT) and the depth trunk
    # (`optimizer_lr_depth_backbone`; None = `optimizer_lr_backbone`).
    optimizer_lr: float = 1e-5
    # AdamW weight decay of every group.
    optimizer_weight_decay: float = 1e-4
    # Learning rate of the RGB trunk.
    optimizer_lr_backbone: float = 1e-5
    # Learning rate of the depth trunk; None: the RGB trunk's.
    optimizer_lr_depth_backbone: float | None = None

    def __post_init__(self):
        super().__post_init__()
        try:
            self._check_fields()
        except ValueError as e:
            # Under `lerobot-train` / `lerobot-eval`, draccus turns a ValueError raised here into
            # "Couldn't instantiate class FocalCVAEConfig using the given arguments." and LeRobot prints
            # only that (draccus.parsers.decoding.decode_dataclass; lerobot.configs.parser.wrap). Logging
            # the reason first is what puts it on the user's terminal; the ValueError stays the API.
            logger.error("Invalid focal_cvae config: %s", e)
            raise
        if (warning := emulated_bf16_warning(self.device, self.use_amp)) is not None:
            logger.warning(warning)

    def _check_fields(self) -> None:
        """Raise ValueError naming the first invalid field and its value; normalise tuple fields."""
        for name in ("vision_backbone", "depth_backbone"):
            value = getattr(self, name)
            if value not in RESNET_NAMES:
                raise ValueError(f"`{name}` must be one of {RESNET_NAMES}. Got {value!r}.")
        if self.n_action_steps is None:
            self.n_action_steps = self.chunk_size
        if self.n_action_steps > self.chunk_size:
            raise ValueError(
                "`n_action_steps` must be <= `chunk_size` (a call predicts chunk_size actions); leave it "
                "unset to execute the whole chunk. "
                f"Got n_action_steps={self.n_action_steps}, chunk_size={self.chunk_size}."
            )
        if self.temporal_ensemble_coeff is not None and self.n_action_steps != 1:
            raise ValueError(
                "`n_action_steps` must be 1 with temporal ensembling (the policy is queried every step). "
                f"Got n_action_steps={self.n_action_steps}, "
                f"temporal_ensemble_coeff={self.temporal_ensemble_coeff}."
            )
        if self.n_obs_steps != 1:
            raise ValueError(f"`n_obs_steps` must be 1. Got {self.n_obs_steps}.")
        if self.reconstruction_loss not in ("mse", "l1"):
            raise ValueError(
                f"`reconstruction_loss` must be 'mse' or 'l1'. Got {self.reconstruction_loss!r}."
            )
        if self.dim_model % self.n_heads:
            raise ValueError(
                f"`dim_model` must be divisible by `n_heads`. Got dim_model={self.dim_model}, "
                f"n_heads={self.n_heads}."
            )
        if self.depth_backbone_stages not in RESNET_STAGES:
            stages = " or ".join(map(str, RESNET_STAGES))
            raise ValueError(f"`depth_backbone_stages` must be {stages}. Got {self.depth_backbone_stages!r}.")
        if self.replace_final_stride_with_dilation and self.depth_backbone_stages != 4:
            raise ValueError(
                "`replace_final_stride_with_dilation` dilates layer4, which `depth_backbone_stages=3` "
                "leaves out: use depth_backbone_stages=4 with it."
            )
        for name in ("depth_downsample", "focal_downsample_factor", "chunk_size", "n_decoder_layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1. Got {getattr(self, name)!r}.")
        if self.saliency_factor <= 0:
            raise ValueError(f"`saliency_factor` must be > 0. Got {self.saliency_factor!r}.")
        self.saliency_sites = tuple(self.saliency_sites)
        unknown = [site for site in self.saliency_sites if site not in SALIENCY_SITES]
        if unknown:
            raise ValueError(
                f"`saliency_sites` must be a subset of {list(SALIENCY_SITES)}. Got unknown {unknown}."
            )
        for name in ("backbone_norm", "depth_backbone_norm"):
            value = getattr(self, name)
            if value not in BACKBONE_NORMS and not (name == "depth_backbone_norm" and value is None):
                raise ValueError(f"`{name}` must be one of {list(BACKBONE_NORMS)}. Got {value!r}.")
        if self.proprio_projection not in PROPRIO_PROJECTIONS:
            raise ValueError(
                f"`proprio_projection` must be one of {list(PROPRIO_PROJECTIONS)}. Got {self.proprio_projection!r}."
            )
        if self.depth_unit not in DEPTH_UNITS:
            raise ValueError(
                f"`depth_unit` must be one of {list(DEPTH_UNITS)} (the unit the dataset records depth in). "
                f"Got {self.depth_unit!r}."
            )
        if self.depth_normalization not in DEPTH_NORMALIZATIONS:
            raise ValueError(
                f"`depth_normalization` must be one of {list(DEPTH_NORMALIZATIONS)}. "
                f"Got {self.depth_normalization!r}."
            )
        if not self.depth_max_valid > self.depth_min_valid:
            raise ValueError(
                f"`depth_max_valid` must be > `depth_min_valid`. Got depth_max_valid={self.depth_max_valid!r}, "
                f"depth_min_valid={self.depth_min_valid!r}."
            )
        if self.rpe_table_size is not None:
            self.rpe_table_size = tuple(self.rpe_table_size)
            if len(self.rpe_table_size) != 2 or not all(
                isinstance(n, int) and n >= 1 for n in self.rpe_table_size
            ):
                raise ValueError(
                    f"`rpe_table_size` must be None or two integers (H, W) >= 1. Got {self.rpe_table_size!r}."
                )
        if self.focal_min_points < 1:
            raise ValueError(f"`focal_min_points` must be >= 1. Got {self.focal_min_points!r}.")
        if not 0.0 <= self.modality_dropout < 0.5:
            raise ValueError(
                f"`modality_dropout` must be in [0, 0.5) (it drops RGB or depth, never both). "
                f"Got {self.modality_dropout!r}."
            )

    def get_optimizer_preset(self) -> AdamWConfig:
        """LeRobot's AdamW with this config's learning rate and weight decay, on torch's fused kernel."""
        from lerobot_focal.policy.optim import FusedAdamWConfig

        return FusedAdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    @property
    def rgb_features(self) -> dict[str, PolicyFeature]:
        """Colour cameras: visual inputs that are not `<cam>_depth` streams."""
        return {k: ft for k, ft in self.image_features.items() if not k.endswith(DEPTH_SUFFIX)}

    @property
    def depth_features(self) -> dict[str, PolicyFeature]:
        """Depth streams present among the inputs, keyed like `observation.images.<cam>_depth`."""
        return {k: ft for k, ft in self.image_features.items() if k.endswith(DEPTH_SUFFIX)}

    @property
    def velocity_feature(self) -> PolicyFeature | None:
        return (self.input_features or {}).get(OBS_VELOCITY)

    @property
    def depth_enabled(self) -> bool:
        """Whether the network reads depth: `use_depth`, resolved against the input features."""
        if self.use_depth is None:
            return bool(self.depth_features)
        return self.use_depth

    def saliency_at(self, site: str) -> bool:
        """Whether the attention at `site` (one of SALIENCY_SITES) is saliency attention."""
        return self.use_saliency and site in self.saliency_sites

    @property
    def trunk_norm(self) -> str:
        """`backbone_norm` with "auto" resolved against `pretrained_backbone_weights`."""
        return resolve_trunk_norm(self.backbone_norm, self.pretrained_backbone_weights)

    @property
    def depth_trunk_norm(self) -> str:
        """`depth_backbone_norm` (or `backbone_norm` when None) with "auto" resolved."""
        return resolve_trunk_norm(
            self.depth_backbone_norm or self.backbone_norm, self.pretrained_backbone_weights
        )

    @property
    def num_encoder_layers(self) -> int:
        return self.n_encoder_layers if self.use_mfa else self.n_encoder_layers_without_mfa

    @property
    def encoder_feedforward_width(self) -> int:
        return self.encoder_dim_feedforward if self.use_mfa else self.dim_feedforward

    @property
    def backbone_stride(self) -> int:
        """Output stride of the ResNet trunks: 32, or 16 with `replace_final_stride_with_dilation`."""
        return 16 if self.replace_final_stride_with_dilation else 32

    def validate_features(self) -> None:
        """Check the input/output features against the switches; raises ValueError naming what is wrong.

        Also resolves `rpe_table_size=None` to the RGB trunk's feature map size of the input frames.
        """
        if not self.rgb_features:
            raise ValueError(
                "focal_cvae needs at least one RGB camera `observation.images.<cam>` among the input "
                f"features. Got {sorted(self.input_features)}."
            )
        if OBS_STATE not in self.input_features:
            raise ValueError(
                f"focal_cvae needs `{OBS_STATE}` (joint positions). Got {sorted(self.input_features)}."
            )
        if self.action_feature is None:
            raise ValueError(f"focal_cvae needs an `action` output. Got {sorted(self.output_features)}.")
        for key, ft in self.rgb_features.items():
            if len(ft.shape) != 3 or ft.shape[0] != 3:
                raise ValueError(f"`{key}` must have 3 channels (C, H, W). Got shape {tuple(ft.shape)}.")
        if self.rpe_table_size is None:
            # Cameras may differ in size: the table resolves the largest map at pixel level, and the
            # others sample it at their own (normalised) displacements.
            stride = self.backbone_stride
            self.rpe_table_size = (
                max(math.ceil(ft.shape[1] / stride) for ft in self.rgb_features.values()),
                max(math.ceil(ft.shape[2] / stride) for ft in self.rgb_features.values()),
            )
        if self.use_depth and not self.depth_features:
            raise ValueError(
                "`use_depth=True` needs a depth stream `observation.images.<cam>_depth` for a camera; the "
                f"input features are {sorted(self.input_features)}. Use an RGB-D dataset, or set "
                "`--policy.use_depth=false` (or leave it unset) to train RGB-only."
            )
        if self.use_depth is None and not self.depth_features:
            logger.info(
                "focal_cvae: the inputs have no `<cam>_depth` stream; running RGB-only (use_depth off)."
            )
        if self.depth_enabled and self.depth_features:
            rgb_only = [k for k in self.rgb_features if f"{k}{DEPTH_SUFFIX}" not in self.depth_features]
            logger.info(
                "focal_cvae: reading depth from %s (unit %s)%s.",
                sorted(self.depth_features),
                self.depth_unit,
                f"; RGB-only cameras: {rgb_only}" if rgb_only else "",
            )
        if self.depth_enabled:
            for key, ft in self.depth_features.items():
                rgb_key = key.removesuffix(DEPTH_SUFFIX)
                if rgb_key not in self.rgb_features:
                    raise ValueError(
                        f"Depth stream `{key}` has no RGB sibling `{rgb_key}`. RGB cameras: "
                        f"{sorted(self.rgb_features)}."
                    )
                rgb_shape = tuple(self.rgb_features[rgb_key].shape)
                if tuple(ft.shape) != (1, *rgb_shape[1:]):
                    raise ValueError(
                        f"`{key}` must have shape (1, H, W) matching `{rgb_key}` {rgb_shape}. "
                        f"Got {tuple(ft.shape)}."
                    )
        for key in (OBS_STATE, OBS_VELOCITY):
            ft = self.input_features.get(key)
            if ft is not None and ft.type is not FeatureType.STATE:
                raise ValueError(f"`{key}` must be a STATE feature. Got {ft.type}.")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
