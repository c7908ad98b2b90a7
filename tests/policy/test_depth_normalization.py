"""`depth_normalization`: "dataset" (the dataset's mean/std, holes imputed with the mean) and "valid" (depth
left in mm by the preprocessor, holes 0, standardised by the network over valid pixels and masked)."""

import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors
from tests.policy.tiny import make_batch, make_config, make_stats

RGB, DEPTH = "observation.images.top", "observation.images.top_depth"
# Hole-skewed dataset statistics, as LeRobot computes them over every pixel.
DEPTH_MEAN, DEPTH_STD = 330.0, 380.0
STEM = "model.vision.depth_backbone.body.conv1.weight"


def _stats(config: FocalCVAEConfig) -> dict[str, dict[str, torch.Tensor]]:
    return make_stats(config, depth_mean=DEPTH_MEAN, depth_std=DEPTH_STD)


def _raw_batch(config: FocalCVAEConfig, *, seed: int = 0, hole_value: float = 0.0) -> dict[str, torch.Tensor]:
    """A training batch as the dataset loader gives it: RGB in [0, 1], depth in mm with a band of holes
    (written as `hole_value`) and a few scattered ones."""
    batch = make_batch(config, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    batch[RGB] = torch.rand(batch[RGB].shape, generator=gen)
    depth = 600 + 300 * torch.rand(batch[DEPTH].shape, generator=gen)
    holes = torch.rand(depth.shape, generator=gen) < 0.1
    holes[..., :30] = True
    batch[DEPTH] = torch.where(holes, torch.full_like(depth, hole_value), depth)
    return batch


def test_an_unknown_depth_normalization_is_refused_with_the_choices():
    with pytest.raises(
        ValueError, match=r"`depth_normalization` must be one of \['dataset', 'valid'\]\. Got 'mean'"
    ):
        FocalCVAEConfig(depth_normalization="mean")


def test_the_dataset_default_normalises_depth_with_the_dataset_statistics_and_imputes_the_mean():
    default, explicit = make_config(), make_config(depth_normalization="dataset")
    assert FocalCVAEConfig().depth_normalization == "dataset"
    outputs = []
    for config in (default, explicit):
        pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
        normalize = next(s for s in pre.steps if type(s).__name__ == "NormalizerProcessorStep")
        assert normalize.normalize_observation_keys is None
        assert pre.steps[-2].fill_values == {DEPTH: DEPTH_MEAN}
        outputs.append(pre(_raw_batch(config)))
    batch = _raw_batch(default)
    valid = batch[DEPTH] > default.depth_min_valid
    expected = torch.where(valid, (batch[DEPTH] - DEPTH_MEAN) / (DEPTH_STD + 1e-8), 0.0)
    assert torch.equal(outputs[0][DEPTH], expected)
    assert outputs[0].keys() == outputs[1].keys()
    for key, value in outputs[0].items():
        other = outputs[1][key]
        assert torch.equal(value, other) if isinstance(value, torch.Tensor) else value == other, key


def _valid_setup(seed: int = 0):
    config = make_config(depth_normalization="valid")
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    torch.manual_seed(seed)
    return config, pre, FocalCVAEPolicy(config)


def test_valid_leaves_depth_in_mm_with_holes_at_zero_whatever_they_read():
    config, pre, policy = _valid_setup()
    raw = _raw_batch(config)
    processed = pre(raw)
    valid = raw[DEPTH] > 0
    assert torch.equal(processed[DEPTH], torch.where(valid, raw[DEPTH], 0.0))
    policy.train()(processed)  # one training batch: the network's statistics
    depth_norm = policy.model.vision.depth_norm.eval()
    reference = depth_norm(processed[DEPTH])
    for hole in (10.0, 5.0, -3.0, float("nan"), float("inf"), -float("inf"), 2e7):
        other = pre(_raw_batch(config, hole_value=hole))
        assert torch.equal(other[DEPTH], processed[DEPTH]), hole
        assert torch.equal(depth_norm(other[DEPTH]), reference), hole
    assert torch.all(reference[:, 0][~valid[:, 0]] == 0) and torch.equal(reference[:, 1:], valid.float())


def test_valid_depth_stays_in_mm_when_fine_tuning_overwrites_the_statistics(tmp_path):
    config, pre, _ = _valid_setup()
    raw = _raw_batch(config)
    pre.save_pretrained(tmp_path)
    loaded = PolicyProcessorPipeline.from_pretrained(
        tmp_path,
        config_filename="policy_preprocessor.json",
        # What lerobot-train does fine-tuning a checkpoint (--policy.path): the dataset's statistics.
        overrides={"normalizer_processor": {"stats": _stats(config)}},
    )
    assert torch.equal(loaded(dict(raw))[DEPTH], pre(dict(raw))[DEPTH])
    assert torch.equal(pre(dict(raw))[DEPTH], torch.where(raw[DEPTH] > 0, raw[DEPTH], 0.0))


def test_the_two_channel_stem_starts_as_the_one_channel_one_with_zero_mask_filters():
    _, _, valid = _valid_setup(seed=0)
    torch.manual_seed(0)
    dataset = FocalCVAEPolicy(make_config())
    stem = valid.state_dict()[STEM]
    assert stem.shape[1] == 2 and torch.equal(stem[:, 1:], torch.zeros_like(stem[:, 1:]))
    reference = dataset.state_dict()
    assert torch.equal(stem[:, :1], reference[STEM])
    # No other weight differs: the validity channel changes nothing at init.
    extra = {k for k in valid.state_dict() if k.startswith("model.vision.depth_norm.")}
    assert extra == {f"model.vision.depth_norm.{b}" for b in ("count", "total", "total_sq")}
    for key, value in valid.state_dict().items():
        if key not in extra and key != STEM:
            assert torch.equal(value, reference[key]), key


def test_a_training_step_with_valid_depth_reaches_both_stem_channels():
    config, pre, policy = _valid_setup()
    loss, terms = policy.train()(pre(_raw_batch(config)))
    loss.backward()
    assert torch.isfinite(loss) and set(terms) == {"l1_loss", "kld_loss"}
    grad = policy.model.vision.depth_backbone.body.conv1.weight.grad
    assert torch.isfinite(grad).all() and grad[:, 0].abs().sum() > 0 and grad[:, 1].abs().sum() > 0
    assert int(policy.model.vision.depth_norm.count) > 0


def test_valid_depth_statistics_round_trip_and_inference_does_not_update_them(tmp_path):
    config, pre, policy = _valid_setup()
    batch = pre(_raw_batch(config))
    with pytest.raises(RuntimeError, match="no depth statistics"):
        policy.predict_action_chunk(batch)  # never trained
    policy.train()(batch)
    policy.train()(pre(_raw_batch(config, seed=1)))
    stats = {k: v.clone() for k, v in policy.model.vision.depth_norm.state_dict().items()}
    actions = policy.predict_action_chunk(batch)
    policy.predict_action_chunk(pre(_raw_batch(config, seed=2)))
    for key, value in policy.model.vision.depth_norm.state_dict().items():
        assert torch.equal(value, stats[key]), key
    policy.save_pretrained(tmp_path)
    loaded = FocalCVAEPolicy.from_pretrained(tmp_path)
    for key, value in loaded.model.vision.depth_norm.state_dict().items():
        assert value.dtype == torch.float64 and torch.equal(value, stats[key]), key
    assert torch.equal(loaded.predict_action_chunk(batch), actions)
