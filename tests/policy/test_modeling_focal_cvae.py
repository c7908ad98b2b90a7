"""FocalCVAEPolicy: training step, inference queue, ablations, modality share, errors, save/load."""

import itertools
import logging

import pytest
import torch

from lerobot_focal.policy.configuration_focal_cvae import SALIENCY_SITES, FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import STATE_DIM, make_batch, make_config, make_features


def test_training_step_backward_reaches_every_block(tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    policy.train()
    loss, info = policy(make_batch(tiny_config))
    assert loss.ndim == 0 and torch.isfinite(loss)
    assert set(info) == {"l1_loss", "kld_loss"}  # L1 by default (the paper preset sets MSE)
    assert loss.item() == pytest.approx(info["l1_loss"] + tiny_config.kl_weight * info["kld_loss"], rel=1e-5)
    loss.backward()
    grads = {n: p.grad for n, p in policy.named_parameters() if p.requires_grad}
    for prefix in (
        "model.vision.rgb_backbone",
        "model.vision.depth_backbone",
        "model.vision.mfa",
        "model.vae_encoder",
        "model.encoder",
        "model.decoder_layers",
        "model.proprio_mlp",
    ):
        group = [g for n, g in grads.items() if n.startswith(prefix)]
        assert group, prefix
        assert any(g is not None and g.abs().sum() > 0 for g in group), f"no gradient reaches {prefix}"


def test_padded_actions_do_not_change_the_loss(tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    policy.eval()  # z = 0, no dropout: the loss is a function of the unpadded actions only
    batch = make_batch(tiny_config)
    loss_a, _ = policy(batch)
    batch["action"][0, -3:] += 1000.0  # the padded tail of sample 0
    loss_b, _ = policy(batch)
    assert torch.allclose(loss_a, loss_b)


@pytest.mark.parametrize("loss", ["l1", "mse"])
def test_per_sample_losses_for_lerobot_sample_weighting(loss):
    # `lerobot-train --sample_weighting...` calls forward(batch, reduction="none") and weights the result.
    config = make_config(reconstruction_loss=loss)
    policy = FocalCVAEPolicy(config)
    policy.eval()  # z = 0: no posterior noise, so the two reductions see the same network output
    batch = make_batch(config, batch_size=3)
    per_sample, terms = policy(batch, reduction="none")
    assert per_sample.shape == (3,) and terms[f"{loss}_loss"] > 0
    # By hand: each sample's error over its own unpadded actions (sample 0 has 3 padded steps).
    actions = policy.model(batch).actions
    err = (actions - batch["action"]).abs() if loss == "l1" else (actions - batch["action"]).square()
    valid = ~batch["action_is_pad"]
    expected = torch.stack([err[i][valid[i]].mean() for i in range(3)])
    torch.testing.assert_close(per_sample, config.reconstruction_weight * expected)
    # Without padding, equal valid counts: their mean is the "mean" loss.
    batch["action_is_pad"][:] = False
    per_sample, _ = policy(batch, reduction="none")
    mean_loss, _ = policy(batch)
    torch.testing.assert_close(per_sample.mean(), mean_loss)
    with pytest.raises(ValueError, match="reduction"):
        policy(batch, reduction="sum")


def test_mse_reconstruction_option():
    config = make_config(reconstruction_loss="mse")
    batch = make_batch(config)
    policy = FocalCVAEPolicy(config).eval()  # eval: z = 0, no dropout, so the loss is the MSE alone
    loss, info = policy(batch)
    assert set(info) == {"mse_loss"}
    predicted = policy.model(batch).actions
    valid = ~batch["action_is_pad"]
    torch.testing.assert_close(loss, (predicted - batch["action"])[valid].square().mean())


def test_select_action_runs_the_model_once_per_chunk(monkeypatch):
    config = make_config(chunk_size=6, n_action_steps=4)
    policy = FocalCVAEPolicy(config)
    calls = []
    original = policy.model.forward
    monkeypatch.setattr(policy.model, "forward", lambda *a, **k: calls.append(1) or original(*a, **k))
    batch = make_batch(config, batch_size=3, with_action=False)
    actions = [policy.select_action(batch) for _ in range(9)]
    assert all(a.shape == (3, STATE_DIM) for a in actions)
    assert len(calls) == 3  # steps 0, 4, 8
    chunk = policy.predict_action_chunk(batch)
    assert torch.allclose(actions[0], chunk[:, 0]) and torch.allclose(actions[3], chunk[:, 3])


def test_temporal_ensembling_queries_every_step():
    config = make_config(chunk_size=5, n_action_steps=1, temporal_ensemble_coeff=0.01)
    policy = FocalCVAEPolicy(config)
    batch = make_batch(config, with_action=False)
    first = policy.select_action(batch)
    chunk = policy.predict_action_chunk(batch)
    assert torch.allclose(first, chunk[:, 0])  # a single chunk ensembles to itself
    assert policy.select_action(batch).shape == (2, STATE_DIM)


def test_inference_is_deterministic_and_uses_z_zero(tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    batch = make_batch(tiny_config, with_action=False)
    assert torch.equal(policy.predict_action_chunk(batch), policy.predict_action_chunk(batch))


@pytest.mark.parametrize(
    ("use_depth", "use_mfa", "use_saliency"), list(itertools.product([False, True], repeat=3))
)
def test_every_ablation_row_trains_and_predicts(use_depth, use_mfa, use_saliency):
    config = make_config(
        use_depth=use_depth, use_mfa=use_mfa, use_saliency=use_saliency, saliency_sites=SALIENCY_SITES
    )
    policy = FocalCVAEPolicy(config)
    has = {n.split(".")[2] for n, _ in policy.named_parameters() if n.startswith("model.vision.")}
    assert ("depth_backbone" in has) == use_depth
    assert ("mfa" in has) == use_mfa
    inner = {type(m).__name__ for m in policy.modules()}
    assert ("SaliencyAttention" in inner) == use_saliency
    assert ("DenseAttention" in inner) == (not use_saliency)
    loss, _ = policy(make_batch(config))
    loss.backward()
    assert policy.predict_action_chunk(make_batch(config, with_action=False)).shape == (2, 10, STATE_DIM)


def test_modality_share_is_a_distribution_and_leaves_outputs_unchanged(tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    batch = make_batch(tiny_config, with_action=False)
    tracked = policy.predict_action_chunk(batch)
    share = policy.last_modality_attention
    assert share.rgb.shape == share.depth.shape == (2,)
    assert torch.allclose(share.rgb + share.depth, torch.ones(2))
    assert ((share.depth > 0) & (share.depth < 1)).all()
    policy.config.track_modality_attention = False
    assert torch.allclose(tracked, policy.predict_action_chunk(batch), atol=1e-6)
    assert policy.last_modality_attention is None


def test_modality_share_matches_a_hand_computation(tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    policy.eval()
    batch = make_batch(tiny_config, with_action=False)
    captured = []
    for layer in policy.model.decoder_layers:
        layer.register_forward_hook(lambda _m, _i, out: captured.append(out.cross_weights))
    policy.predict_action_chunk(batch)
    weights = captured[0]  # (B, h, k, 2 + N) with one decoder layer
    n_rgb, n_depth = 3 * 4, 2 * 2  # 96x128 RGB -> 3x4 map, depth at half resolution -> 2x2
    assert weights.shape[-1] == 2 + n_rgb + n_depth
    depth = weights[..., 2 + n_rgb :].sum(-1)
    rgb = weights[..., 2 : 2 + n_rgb].sum(-1)
    expected = (depth / (depth + rgb)).mean(dim=(1, 2))
    assert torch.allclose(policy.last_modality_attention.depth, expected, atol=1e-6)


@pytest.mark.parametrize("site", SALIENCY_SITES)
def test_saliency_sites_choose_which_attentions_are_saliency(site):
    model = FocalCVAEPolicy(make_config(saliency_sites=(site,))).model
    modules = {
        "vae_encoder": [layer.self_attn.attention for layer in model.vae_encoder.layers],
        "encoder": [layer.self_attn.attention for layer in model.encoder.layers],
        "decoder_self": [layer.self_attn.attention for layer in model.decoder_layers],
        "decoder_cross": [layer.cross_attn.attention for layer in model.decoder_layers],
    }
    for name, attentions in modules.items():
        expected = "SaliencyAttention" if name == site else "DenseAttention"
        assert {type(a).__name__ for a in attentions} == {expected}, name
    # use_saliency=False turns every site dense whatever the list says.
    dense = FocalCVAEPolicy(make_config(saliency_sites=(site,), use_saliency=False)).model
    assert "SaliencyAttention" not in {type(m).__name__ for m in dense.modules()}
    with pytest.raises(ValueError, match=r"saliency_sites.*decoder_cross.*Got unknown \['decoder'\]"):
        make_config(saliency_sites=("decoder",))


def test_active_depth_share_averages_only_the_attended_rows():
    config = make_config(saliency_sites=SALIENCY_SITES)
    policy = FocalCVAEPolicy(config).eval()
    batch = make_batch(config, with_action=False)
    captured = []
    for layer in policy.model.decoder_layers:
        layer.register_forward_hook(lambda _m, _i, out: captured.append(out))
    policy.predict_action_chunk(batch)
    weights, active = captured[0].cross_weights, captured[0].cross_active  # (B, h, k, 2 + N), (B, h, k)
    n_rgb, n_depth = 3 * 4, 2 * 2
    depth, rgb = weights[..., 2 + n_rgb :].sum(-1), weights[..., 2 : 2 + n_rgb].sum(-1)
    row_share = depth / (depth + rgb)
    share = policy.last_modality_attention
    # chunk 10: u = 5 * ceil(ln 10) = 15 >= 10, so saliency keeps every query and all rows are active;
    # a smaller factor makes some rows inactive (uniform).
    assert active.all()
    torch.testing.assert_close(share.depth_active, share.depth)
    config = make_config(saliency_sites=SALIENCY_SITES, saliency_factor=1.0)
    policy = FocalCVAEPolicy(config).eval()
    captured.clear()
    for layer in policy.model.decoder_layers:
        layer.register_forward_hook(lambda _m, _i, out: captured.append(out))
    policy.predict_action_chunk(batch)
    weights, active = captured[0].cross_weights, captured[0].cross_active
    assert 0 < active.float().mean() < 1
    depth, rgb = weights[..., 2 + n_rgb :].sum(-1), weights[..., 2 : 2 + n_rgb].sum(-1)
    row_share = depth / (depth + rgb)
    expected = (row_share * active).sum(dim=(1, 2)) / active.sum(dim=(1, 2))
    share = policy.last_modality_attention
    torch.testing.assert_close(share.depth_active, expected)
    assert share.uniform_depth == pytest.approx(n_depth / (n_rgb + n_depth))
    # Inactive rows are uniform over the memory, so their depth share is exactly the uniform share.
    torch.testing.assert_close(row_share[~active], torch.full_like(row_share[~active], share.uniform_depth))


def test_modality_dropout_blanks_whole_modalities_in_training_only():
    config = make_config(modality_dropout=0.45)
    policy = FocalCVAEPolicy(config).train()
    torch.manual_seed(0)
    batch = make_batch(config, batch_size=64)
    dropped = policy._drop_modalities(batch)
    rgb_off = (dropped["observation.images.top"] == 0).flatten(1).all(1)
    depth_off = (dropped["observation.images.top_depth"] == 0).flatten(1).all(1)
    assert not (rgb_off & depth_off).any()  # never both
    assert 15 < int(rgb_off.sum()) < 45 and 15 < int(depth_off.sum()) < 45
    kept = ~(rgb_off | depth_off)
    torch.testing.assert_close(dropped["observation.images.top"][kept], batch["observation.images.top"][kept])
    torch.testing.assert_close(dropped["observation.state"], batch["observation.state"])
    loss, _ = policy(batch)
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="modality_dropout"):
        make_config(modality_dropout=0.5)


def test_trunks_are_normalised_when_trained_from_scratch():
    names = lambda p: {type(m).__name__ for m in p.model.vision.modules()}  # noqa: E731
    assert "BatchNorm2d" in names(FocalCVAEPolicy(make_config()))
    assert "FrozenBatchNorm2d" not in names(FocalCVAEPolicy(make_config()))
    assert "GroupNorm" in names(FocalCVAEPolicy(make_config(backbone_norm="group_norm")))
    frozen = FocalCVAEPolicy(make_config(backbone_norm="frozen_batch_norm"))
    assert {"GroupNorm", "BatchNorm2d"}.isdisjoint(names(frozen)) and "FrozenBatchNorm2d" in names(frozen)
    assert make_config(pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1").trunk_norm == (
        "frozen_batch_norm"
    )
    with pytest.raises(ValueError, match=r"backbone_norm.*group_norm.*Got 'instance'"):
        make_config(backbone_norm="instance")


def test_rgb_only_dataset_runs_without_depth_and_says_so(caplog):
    config = make_config(depth=False)
    with caplog.at_level(logging.INFO):
        policy = FocalCVAEPolicy(config)
    assert "RGB-only" in caplog.text
    assert not config.depth_enabled
    assert policy.predict_action_chunk(make_batch(config, with_action=False)).shape == (2, 10, STATE_DIM)
    assert policy.last_modality_attention is None  # nothing to share between


def test_multi_camera_and_no_velocity():
    config = make_config(cameras=("top", "angle"), velocity=False)
    policy = FocalCVAEPolicy(config)
    loss, _ = policy(make_batch(config))
    assert torch.isfinite(loss)


def test_invalid_depth_never_reaches_the_loss_as_nan(tiny_config):
    from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors

    key = "observation.images.top_depth"
    stats = {}
    for k, ft in tiny_config.input_features.items():
        shape = (ft.shape[0], 1, 1) if len(ft.shape) == 3 else ft.shape
        stats[k] = {"mean": torch.zeros(shape), "std": torch.ones(shape)}
    stats[key] = {"mean": torch.full((1, 1, 1), 900.0), "std": torch.full((1, 1, 1), 100.0)}
    stats["action"] = {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)}
    pre, _ = make_focal_cvae_pre_post_processors(tiny_config, stats)
    batch = make_batch(tiny_config)
    batch["observation.images.top"] = torch.rand_like(batch["observation.images.top"])  # float RGB: [0, 1]
    depth = torch.full_like(batch[key], 1000.0)
    depth[:, :, :10] = 0.0
    depth[:, :, 10:20] = float("nan")
    depth[:, :, 20:30] = float("inf")
    batch[key] = depth
    processed = pre(batch)
    assert torch.isfinite(processed[key]).all()
    assert torch.all(processed[key][:, :, :30] == 0.0)  # imputed with the mean -> normalised to 0
    assert torch.allclose(processed[key][:, :, 30:], torch.tensor(1.0))
    loss, _ = FocalCVAEPolicy(tiny_config)(processed)
    assert torch.isfinite(loss)


def test_errors_name_what_was_expected():
    with pytest.raises(ValueError, match="use_depth=True"):
        FocalCVAEPolicy(make_config(depth=False, use_depth=True))
    with pytest.raises(ValueError, match=r"must have shape \(1, H, W\) matching"):
        FocalCVAEPolicy(make_config(depth_hw=(48, 64)))
    with pytest.raises(ValueError, match="n_action_steps"):
        FocalCVAEConfig(chunk_size=10, n_action_steps=20)
    with pytest.raises(ValueError, match="temporal ensembling"):
        FocalCVAEConfig(chunk_size=10, n_action_steps=5, temporal_ensemble_coeff=0.01)
    with pytest.raises(ValueError, match="vision_backbone"):
        FocalCVAEConfig(vision_backbone="vit")
    config = make_config()
    policy = FocalCVAEPolicy(config)
    batch = make_batch(config)
    batch["action"] = batch["action"][..., :7]
    with pytest.raises(ValueError, match=r"`action` must be \(B, chunk_size=10, 14\)\. Got \(2, 10, 7\)"):
        policy(batch)
    batch = make_batch(config)
    batch["observation.images.top_depth"] = batch["observation.images.top_depth"][..., :64]
    with pytest.raises(ValueError, match="top_depth"):
        policy(batch)


def test_save_load_round_trip_gives_identical_actions(tmp_path, tiny_config):
    policy = FocalCVAEPolicy(tiny_config)
    policy.save_pretrained(tmp_path)
    assert (tmp_path / "config.json").exists() and (tmp_path / "model.safetensors").exists()
    loaded = FocalCVAEPolicy.from_pretrained(tmp_path)
    batch = make_batch(tiny_config, with_action=False)
    assert torch.equal(policy.predict_action_chunk(batch), loaded.predict_action_chunk(batch))


def test_rpe_table_size_is_derived_from_the_frames_and_round_trips(tmp_path):
    config = make_config(rpe_table_size=None)  # 96x128 frames
    policy = FocalCVAEPolicy(config)
    assert config.rpe_table_size == (3, 4)  # ceil(H / 32), ceil(W / 32)
    policy.save_pretrained(tmp_path)
    loaded = FocalCVAEPolicy.from_pretrained(tmp_path)
    assert loaded.config.rpe_table_size == (3, 4)
    batch = make_batch(config, with_action=False)
    assert torch.equal(policy.predict_action_chunk(batch), loaded.predict_action_chunk(batch))

    for hw, dilation, expected in (
        ((120, 160), False, (4, 5)),
        ((480, 640), False, (15, 20)),
        ((96, 128), True, (6, 8)),
    ):
        config = make_config(rpe_table_size=None, replace_final_stride_with_dilation=dilation)
        config.input_features = make_features(hw=hw)
        config.validate_features()
        assert config.rpe_table_size == expected
    explicit = make_config(rpe_table_size=[15, 20])
    explicit.validate_features()
    assert explicit.rpe_table_size == (15, 20)  # an explicit value is kept (as a tuple)
    with pytest.raises(ValueError, match="rpe_table_size"):
        FocalCVAEConfig(rpe_table_size=(0, 4))


def test_loading_another_policy_type_is_refused(tmp_path):
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    config = make_config()
    act_config = ACTConfig(
        pretrained_backbone_weights=None,
        dim_model=32,
        n_heads=4,
        dim_feedforward=64,
        chunk_size=10,
        n_action_steps=10,
        n_encoder_layers=1,
        n_vae_encoder_layers=1,
        device="cpu",
    )
    act_config.input_features = {k: v for k, v in config.input_features.items() if "depth" not in k}
    act_config.output_features = config.output_features
    ACTPolicy(act_config).save_pretrained(tmp_path)
    with pytest.raises(TypeError, match="belongs to another policy"):
        FocalCVAEPolicy.from_pretrained(tmp_path)


def test_model_card_names_focal_cvae_and_cites_the_paper(tiny_config, monkeypatch):
    from huggingface_hub import ModelCard

    # ModelCard.validate posts the card to the Hub's YAML validator; nothing can reach it here.
    monkeypatch.setattr(ModelCard, "validate", lambda self, repo_type=None: None)
    card = FocalCVAEPolicy(tiny_config).generate_model_card("local/demo", "focal_cvae", None, None)
    assert "focal_cvae" in card.content
    assert "Focal-CVAE" in card.text and "@misc{shen2025focalcvae" in card.text
    assert "This is a **focal_cvae** policy trained with" not in card.text
    # A Hub user learns what to install, sees an RGB-D camera in the robot command, and one citation.
    assert "lerobot_policy_focal_cvae" in card.text and "Unknown policy name 'focal_cvae'" in card.text
    assert "type: intelrealsense" in card.text and "use_depth: true" in card.text
    assert "width: 128, height: 96" in card.text and "type: opencv" not in card.text
    assert card.text.count("## Citation") == 1 and "cadene2024lerobot" in card.text
    assert "linked in the description above" not in card.text
    assert "fps: <fps of the recording>" in card.text and "fps: 30" not in card.text


def test_model_card_writes_an_rgb_only_camera_as_an_opencv_camera(monkeypatch):
    from huggingface_hub import ModelCard

    monkeypatch.setattr(ModelCard, "validate", lambda self, repo_type=None: None)
    config = make_config(cameras=("front", "wrist"))
    del config.input_features["observation.images.wrist_depth"]  # an RGB-D front camera, an RGB wrist
    text = FocalCVAEPolicy(config).generate_model_card("local/demo", "focal_cvae", None, None).text
    assert "front: {type: intelrealsense" in text and "use_depth: true" in text
    assert "wrist: {type: opencv, index_or_path: <index_or_path_wrist>" in text


@pytest.mark.parametrize("stages,uniform_depth", [(4, 4 / 16), (3, 12 / 24)])
def test_three_depth_stages_give_depth_as_many_tokens_as_rgb_at_half_resolution(stages, uniform_depth):
    # 96 x 128 frames: RGB map 3 x 4; depth at 48 x 64 gives 2 x 2 after layer4, 3 x 4 after layer3.
    config = make_config(depth_downsample=2, depth_backbone_stages=stages)
    policy = FocalCVAEPolicy(config)
    assert policy.model.vision.depth_backbone.out_channels == (512 if stages == 4 else 256)
    policy.predict_action_chunk(make_batch(config, with_action=False))
    assert policy.last_modality_attention.uniform_depth == pytest.approx(uniform_depth)
    loss, _ = policy.forward(make_batch(config))
    loss.backward()
    assert (
        torch.isfinite(loss)
        and policy.model.vision.depth_backbone.body.layer3[0].conv1.weight.grad.abs().sum() > 0
    )


def test_three_depth_stages_and_dilation_are_refused_together():
    with pytest.raises(ValueError, match="depth_backbone_stages=4 with it"):
        make_config(
            depth_backbone_stages=3, replace_final_stride_with_dilation=True, vision_backbone="resnet50"
        )


def test_a_rig_may_mix_rgbd_and_rgb_only_cameras_of_different_sizes():
    # An RGB-D front camera at 96x128 and an RGB-only wrist camera at 64x96 (maps 3x4 and 2x3).
    from lerobot.configs import FeatureType, PolicyFeature

    config = make_config()
    config.input_features = {
        **make_features(cameras=("top",)),
        "observation.images.wrist": PolicyFeature(FeatureType.VISUAL, (3, 64, 96)),
    }
    policy = FocalCVAEPolicy(config)
    assert policy.model.depth_of == {
        "observation.images.top": "observation.images.top_depth",
        "observation.images.wrist": None,
    }
    cross_calls = []
    policy.model.vision.mfa.rgb_cross.register_forward_hook(lambda *args: cross_calls.append(1))
    loss, _ = policy(make_batch(config))
    loss.backward()
    assert cross_calls == [1]  # only the RGB-D camera goes through the cross-modal attention
    assert policy.model.vision.depth_backbone.body.conv1.weight.grad.abs().sum() > 0
    policy.predict_action_chunk(make_batch(config, with_action=False))
    # Tokens: top RGB 3x4 + top depth (48x64 -> 2x2) + wrist RGB 2x3 = 12 + 4 + 6.
    assert policy.last_modality_attention.uniform_depth == pytest.approx(4 / 22)


def test_n_action_steps_follows_chunk_size_unless_given():
    from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig

    assert FocalCVAEConfig().n_action_steps == 100
    assert FocalCVAEConfig(chunk_size=10).n_action_steps == 10  # `--policy.chunk_size=10` alone
    assert FocalCVAEConfig(chunk_size=10, n_action_steps=4).n_action_steps == 4


def test_the_act_like_switches_give_acts_proprioception_and_final_norm():
    policy = FocalCVAEPolicy(make_config(proprio_projection="linear", decoder_final_norm=True))
    assert isinstance(policy.model.proprio_mlp, torch.nn.Linear)
    assert policy.model.proprio_mlp.in_features == 2 * STATE_DIM  # [state, velocity]
    assert isinstance(policy.model.decoder_norm, torch.nn.LayerNorm)
    default = FocalCVAEPolicy(make_config())
    assert isinstance(default.model.proprio_mlp, torch.nn.Sequential)
    assert isinstance(default.model.decoder_norm, torch.nn.Identity)
    loss, _ = policy(make_batch(policy.config))
    loss.backward()
    assert policy.model.proprio_mlp.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match=r"`proprio_projection` must be one of \['mlp', 'linear'\]"):
        make_config(proprio_projection="conv")
