"""Held-out action error against a hand computation, on a tiny RGB-D dataset and tiny focal_cvae checkpoints."""

import math

import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_focal.bench.run.measure import load_checkpoint
from lerobot_focal.bench.run.offline import (
    FRAME_STRIDE,
    HeldoutFrames,
    action_l1,
    action_l1_by_segment,
    batch_norms_on_batch_statistics,
    checkpoint_steps,
    heldout_action_l1,
    heldout_frames,
    load_heldout_frames,
    offline_curve,
)
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors
from tests.policy.tiny import make_batch, make_config
from tests.policy.tiny_dataset import write_tiny_rgbd_dataset

EPISODES, FRAMES, FPS = 2, 20, 50


def _save_checkpoint(path, stats, *, zero_head: bool = False, seed: int = 0):
    torch.manual_seed(seed)
    config = make_config()
    policy = FocalCVAEPolicy(config)
    if zero_head:
        with torch.no_grad():
            policy.model.action_head.weight.zero_()
            policy.model.action_head.bias.zero_()
    pre, post = make_focal_cvae_pre_post_processors(config, dataset_stats=stats)
    policy.save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return path


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("offline")
    root = tmp / "heldout"
    write_tiny_rgbd_dataset(root, repo_id="local/heldout", episodes=EPISODES, frames=FRAMES)
    stats = LeRobotDataset("local/heldout", root=root).meta.stats
    train_dir = tmp / "train"
    ckpts = train_dir / "checkpoints"
    zero = _save_checkpoint(ckpts / "000002" / "pretrained_model", stats, zero_head=True)
    trained = _save_checkpoint(ckpts / "000004" / "pretrained_model", stats)
    (ckpts / "last").symlink_to("000004")
    return root, train_dir, zero, trained


def _hand_l1(
    checkpoint, root, *, blank_depth: bool, blank_rgb: bool = False, frame_range: tuple[int, int] = (0, 10**9)
) -> tuple[float, int]:
    """preprocess -> predict -> masked mean |error|, one frame at a time (those whose frame_index is in
    [start, end)); and the number of pads seen."""
    policy, pre, _ = load_checkpoint(checkpoint)
    chunk = policy.config.chunk_size
    ds = LeRobotDataset(
        "local/heldout", root=root, delta_timestamps={"action": [i / FPS for i in range(chunk)]}
    )
    total, count, pads = 0.0, 0, 0
    with torch.no_grad():
        for i in range(0, len(ds), FRAME_STRIDE):
            item = ds[i]
            if not frame_range[0] <= int(item["frame_index"]) < frame_range[1]:
                continue
            batch = {k: v.unsqueeze(0) for k, v in item.items() if isinstance(v, torch.Tensor)}
            if blank_depth:
                batch["observation.images.top_depth"] = torch.zeros_like(
                    batch["observation.images.top_depth"]
                )
            if blank_rgb:
                batch["observation.images.top"] = torch.zeros_like(batch["observation.images.top"])
            batch = pre(batch)
            pred = policy.predict_action_chunk(batch)
            valid = ~batch["action_is_pad"][0]
            total += float((pred[0] - batch["action"][0]).abs()[valid].double().sum())
            count += int(valid.sum()) * pred.shape[-1]
            pads += int((~valid).sum())
    return total / count, pads


def test_heldout_l1_equals_a_hand_computation(setup):
    root, _, _, trained = setup
    assert heldout_frames(EPISODES * FRAMES) == list(range(0, 40, 5))
    values = {}
    for blank in (False, True):
        expected, pads = _hand_l1(trained, root, blank_depth=blank)
        assert pads > 0  # frames 15 and 35 reach past their episode's end: padded entries are masked
        # Batches of 3 over 8 frames: uneven batches, aggregated per entry, not per batch.
        values[blank] = heldout_action_l1(trained, root, blank_depth=blank, batch_size=3)
        assert values[blank] == pytest.approx(expected, rel=1e-5)
    assert values[True] != pytest.approx(values[False], rel=1e-3)  # the tiny policy reads depth
    expected, _ = _hand_l1(trained, root, blank_depth=False, blank_rgb=True)
    no_rgb = heldout_action_l1(trained, root, blank_rgb=True, batch_size=3)
    assert no_rgb == pytest.approx(expected, rel=1e-5)
    # A random tiny trunk barely reads colour, but it does (0.9037 against 0.9044 when written).
    assert abs(no_rgb - values[False]) > 1e-5 and abs(no_rgb - values[True]) > 1e-5


def test_segment_l1_is_the_l1_of_the_frames_inside_each_segment(setup):
    """Each segment against the hand computation over its frames (frame_index 0, 5 | 10, 15 of both
    episodes; the late ones carry the padded chunks), a segment with no scored frame is None, and the
    whole-episode segment is the overall figure."""
    root, _, _, trained = setup
    policy, pre, _ = load_checkpoint(trained)
    frames = load_heldout_frames(root, policy.config, batch_size=3)
    segments = {"early": (0, 10), "late": (10, FRAMES), "after": (FRAMES, 2 * FRAMES), "all": (0, FRAMES)}
    for blank in (False, True):
        got = action_l1_by_segment(policy, pre, frames, segments, blank_depth=blank)
        for name in ("early", "late"):
            expected, _ = _hand_l1(trained, root, blank_depth=blank, frame_range=segments[name])
            assert got[name] == pytest.approx(expected, rel=1e-5), (name, blank)
        assert got["after"] is None
        assert got["all"] == pytest.approx(action_l1(policy, pre, frames, blank_depth=blank), rel=1e-9)
        assert got["early"] != pytest.approx(got["late"], rel=1e-3)


def test_zero_action_head_gives_the_mean_normalised_target(setup):
    root, _, zero, _ = setup
    stats = LeRobotDataset("local/heldout", root=root).meta.stats["action"]
    mean, std = torch.as_tensor(stats["mean"]).float(), torch.as_tensor(stats["std"]).float()
    ds = LeRobotDataset("local/heldout", root=root, delta_timestamps={"action": [i / FPS for i in range(10)]})
    targets = []
    for i in range(0, len(ds), FRAME_STRIDE):
        item = ds[i]
        targets.append(((item["action"] - mean) / (std + 1e-8))[~item["action_is_pad"]])
    expected = torch.cat(targets).abs().double().mean().item()
    assert heldout_action_l1(zero, root) == pytest.approx(expected, rel=1e-6)
    # Depth cannot move a zero head.
    assert heldout_action_l1(zero, root, blank_depth=True) == pytest.approx(expected, rel=1e-6)


def test_batch_statistics_score_equals_batch_norms_in_training_mode_and_leaves_the_policy_as_it_was(setup):
    root, _, _, trained = setup
    policy, pre, _ = load_checkpoint(trained)
    frames = load_heldout_frames(root, policy.config, batch_size=3)
    norms = [m for m in policy.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert norms  # the tiny policy's trunks are batch-normalised (backbone_norm "auto", no weights)
    before = [
        (m.momentum, m.running_mean.clone(), m.running_var.clone(), int(m.num_batches_tracked)) for m in norms
    ]

    # Reference: a second copy with its norms switched to training mode by hand, batch by batch.
    reference, _, _ = load_checkpoint(trained)
    reference.eval()
    for m in reference.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.train()
    total, count = 0.0, 0
    with torch.no_grad():
        for raw in frames.batches:
            # lerobot-train's step: uint8 camera frames to [0, 1]; depth (mm) is not uint8 and stays as it is.
            batch = {
                k: v.float() / 255 if getattr(v, "dtype", None) == torch.uint8 else v for k, v in raw.items()
            }
            batch = pre(batch)
            err = (reference.model(batch).actions - batch["action"]).abs()[~batch["action_is_pad"]]
            total, count = total + float(err.double().sum()), count + err.numel()

    adapted = action_l1(policy, pre, frames, batch_statistics=True)
    assert adapted == pytest.approx(total / count, rel=1e-5)
    assert adapted != pytest.approx(action_l1(policy, pre, frames), rel=1e-3)  # fresh running stats differ
    for m, (momentum, mean, var, tracked) in zip(norms, before, strict=True):
        assert not m.training and m.momentum == momentum and int(m.num_batches_tracked) == tracked
        assert torch.equal(m.running_mean, mean) and torch.equal(m.running_var, var)
    with batch_norms_on_batch_statistics(policy) as count_of_norms:
        assert count_of_norms == len(norms)
    assert not any(m._forward_pre_hooks for m in norms)  # the hooks are gone after the block


def test_offline_curve_scores_every_numbered_checkpoint(setup):
    root, train_dir, zero, trained = setup
    curve = offline_curve(train_dir, root, reads_depth=True, max_frames=4)
    assert curve["steps"] == [2, 4]  # `last` (a link to 000004) is not counted twice
    assert curve["action_l1"] == [
        pytest.approx(heldout_action_l1(zero, root, max_frames=4), rel=1e-6),
        pytest.approx(heldout_action_l1(trained, root, max_frames=4), rel=1e-6),
    ]
    assert all(math.isfinite(v) for v in curve["action_l1_depth_blanked"])
    rgb_only = offline_curve(train_dir, root, reads_depth=False, max_frames=2)
    assert rgb_only["action_l1_depth_blanked"] == [None, None]
    assert heldout_frames(40, max_frames=3) == [0, 20, 35]  # spread over both episodes


def test_offline_curve_every_scores_only_the_multiples(setup):
    root, train_dir, _, trained = setup
    assert [step for step, _ in checkpoint_steps(train_dir, every=4)] == [4]
    curve = offline_curve(train_dir, root, reads_depth=False, max_frames=4, every=4)
    assert curve["steps"] == [4]
    assert curve["action_l1"] == [pytest.approx(heldout_action_l1(trained, root, max_frames=4), rel=1e-6)]
    with pytest.raises(FileNotFoundError, match="at a multiple of 3 steps"):
        offline_curve(train_dir, root, reads_depth=False, every=3)


def test_offline_curve_keeps_the_steps_an_earlier_invocation_scored(setup):
    root, train_dir, _, trained = setup
    earlier = {"steps": [2], "action_l1": [123.0], "action_l1_depth_blanked": [456.0]}
    curve = offline_curve(train_dir, root, reads_depth=True, max_frames=4, scored=earlier)
    assert curve["steps"] == [2, 4]
    assert curve["action_l1"][0] == 123.0 and curve["action_l1_depth_blanked"][0] == 456.0  # not re-scored
    assert curve["action_l1"][1] == pytest.approx(heldout_action_l1(trained, root, max_frames=4), rel=1e-6)


def test_offline_curve_rgb_blanked_is_the_black_frame_error(setup):
    root, train_dir, zero, trained = setup
    curve = offline_curve(train_dir, root, reads_depth=False, rgb_blanked=True, max_frames=4)
    assert curve["action_l1_rgb_blanked"] == [
        pytest.approx(heldout_action_l1(zero, root, max_frames=4, blank_rgb=True), rel=1e-6),
        pytest.approx(heldout_action_l1(trained, root, max_frames=4, blank_rgb=True), rel=1e-6),
    ]
    assert curve["action_l1_rgb_blanked"][1] != pytest.approx(curve["action_l1"][1], rel=1e-6)
    assert "action_l1_rgb_blanked" not in offline_curve(train_dir, root, reads_depth=False, max_frames=4)


def test_offline_curve_adds_only_the_figures_an_earlier_curve_lacks(setup):
    root, train_dir, zero, _ = setup
    # A curve written before `rgb_blanked` existed: its steps keep their values, only the new figure is scored.
    earlier = {"steps": [2, 4], "action_l1": [123.0, 124.0], "action_l1_depth_blanked": [456.0, 457.0]}
    curve = offline_curve(train_dir, root, reads_depth=True, rgb_blanked=True, max_frames=4, scored=earlier)
    assert curve["action_l1"] == [123.0, 124.0] and curve["action_l1_depth_blanked"] == [456.0, 457.0]
    assert curve["action_l1_rgb_blanked"][0] == pytest.approx(
        heldout_action_l1(zero, root, max_frames=4, blank_rgb=True), rel=1e-6
    )


def test_load_checkpoint_applies_config_overrides_before_the_policy_is_built(setup):
    _, _, _, trained = setup
    policy, _, _ = load_checkpoint(trained, n_action_steps=1)
    assert policy.config.n_action_steps == 1 and policy.config.chunk_size == 10
    calls = []
    policy.model.register_forward_hook(lambda *args: calls.append(1))
    batch = make_batch(policy.config, batch_size=1, with_action=False)
    for _ in range(3):
        policy.select_action(batch)
    assert len(calls) == 3  # the queue reset() built holds one action: the model runs every step
    with pytest.raises(ValueError, match="n_action_steps"):
        load_checkpoint(trained, n_action_steps=11)  # checked by the config like any other value
    with pytest.raises(TypeError, match="no_such_field"):
        load_checkpoint(trained, no_such_field=1)


def test_blanking_a_stream_the_recording_lacks_names_the_cameras_it_has():
    rgb_only = HeldoutFrames([], ("observation.images.top",))
    with pytest.raises(
        ValueError, match=r"`blank_depth` needs a `<cam>_depth` stream.*observation.images.top"
    ):
        action_l1(None, None, rgb_only, blank_depth=True)
    depth_only = HeldoutFrames([], ("observation.images.top_depth",))
    with pytest.raises(ValueError, match="`blank_rgb` needs a colour camera"):
        action_l1(None, None, depth_only, blank_rgb=True)
