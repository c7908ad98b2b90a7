"""Every input a LeRobot user can hand focal_cvae gets a correct result or a clear error:
input dtypes (property-based), the camera shape contract at inference, and non-finite outputs."""

import functools
import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lerobot.processor import PolicyProcessorPipeline

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from lerobot_focal.policy.processor_focal_cvae import (
    ConvertInputDtypesProcessorStep,
    ImputeInvalidDepthProcessorStep,
    make_focal_cvae_pre_post_processors,
)
from tests.policy.tiny import STATE_DIM, make_config, make_features, make_stats

HW = (48, 64)
RGB, DEPTH, STATE, VELOCITY = (
    "observation.images.top",
    "observation.images.top_depth",
    "observation.state",
    "observation.velocity",
)
DEPTH_MEAN, DEPTH_STD = 900.0, 100.0
DEPTH_DTYPES = ["uint8", "int8", "int16", "uint16", "int32", "int64", "float16", "float32", "float64"]
RGB_DTYPES = ["uint8", "float16", "float32", "float64"]
PROPERTY = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _config(**overrides) -> FocalCVAEConfig:
    config = make_config(**overrides)
    config.input_features = make_features(hw=HW)
    return config


def _stats(config: FocalCVAEConfig) -> dict[str, dict[str, torch.Tensor]]:
    return make_stats(config, depth_mean=DEPTH_MEAN, depth_std=DEPTH_STD)


@functools.cache
def _setup():
    """One tiny policy and its processors for every example (building them dominates a forward)."""
    torch.manual_seed(0)
    config = _config()
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    return FocalCVAEPolicy(config), pre


def _frames(rng: np.random.Generator, n: int | None, rgb_dtype: str, depth_dtype: str, specials: list):
    """RGB (3, H, W) and depth (1, H, W) frames, batched unless `n` is None, in the given dtypes."""
    lead = () if n is None else (n,)
    rgb = rng.random((*lead, 3, *HW))
    rgb = (rgb * 255).round().astype(np.uint8) if rgb_dtype == "uint8" else rgb.astype(rgb_dtype)
    depth = rng.uniform(300, 1500, (*lead, 1, *HW))
    flat = depth.reshape(-1)
    flat[rng.random(flat.size) < 0.1] = 0.0  # holes: no measurement
    for value in specials:  # NaN, inf, the dtype's extremes, ...
        flat[rng.integers(flat.size, size=4)] = value
    if np.issubdtype(np.dtype(depth_dtype), np.integer):
        info = np.iinfo(depth_dtype)
        depth = np.clip(np.nan_to_num(depth, nan=0, posinf=info.max, neginf=info.min), info.min, info.max)
    with np.errstate(over="ignore", invalid="ignore"):
        depth = depth.astype(depth_dtype)  # uint8 / int8 depth saturates: still an integer depth
    return rgb, depth


@st.composite
def observations(draw, *, unbatched: bool):
    depth_dtype = draw(st.sampled_from(DEPTH_DTYPES))
    rgb_dtype = draw(st.sampled_from(RGB_DTYPES))
    # Training batches start at 2: the default batch-norm trunks cannot train on a 1 x 1 depth map of one
    # image (test_backbones checks the error that says so).
    n = draw(st.sampled_from([None, 1, 3, 5] if unbatched else [2, 3, 5]))
    if np.issubdtype(np.dtype(depth_dtype), np.integer):
        info = np.iinfo(depth_dtype)
        pool = [float(info.max), float(info.min), 65535.0, 1.0]
    else:
        top = float(np.finfo(depth_dtype).max)
        pool = [math.nan, math.inf, -math.inf, top, -top, 1e6, 1e30, -5.0, 1e-30]
    specials = draw(st.lists(st.sampled_from(pool), max_size=4))
    seed = draw(st.integers(0, 2**16))
    as_torch = draw(st.booleans())
    rng = np.random.default_rng(seed)
    rgb, depth = _frames(rng, n, rgb_dtype, depth_dtype, specials)
    state_dtype = draw(st.sampled_from(["float32", "float64", "int64"]))
    lead = () if n is None else (n,)
    obs = {
        RGB: rgb,
        DEPTH: depth,
        STATE: rng.normal(size=(*lead, STATE_DIM)).astype(state_dtype),
        VELOCITY: rng.normal(size=(*lead, STATE_DIM)).astype(state_dtype),
    }
    if as_torch:
        obs = {k: torch.from_numpy(v) for k, v in obs.items()}
    return obs, n


@PROPERTY
@given(observations(unbatched=False))
def test_any_input_dtype_gives_a_finite_training_loss(drawn):
    obs, n = drawn
    policy, pre = _setup()
    action = torch.randn(n, policy.config.chunk_size, STATE_DIM)
    batch = pre({**obs, "action": action, "action_is_pad": torch.zeros(n, policy.config.chunk_size).bool()})
    for key in (RGB, DEPTH, STATE, VELOCITY):
        assert batch[key].dtype == torch.float32 and torch.isfinite(batch[key]).all(), key
    policy.train()
    loss, _ = policy(batch)
    assert torch.isfinite(loss)


@PROPERTY
@given(observations(unbatched=True))
def test_any_input_dtype_gives_finite_actions(drawn):
    obs, n = drawn
    policy, pre = _setup()
    batch = pre(obs)
    chunk = policy.predict_action_chunk(batch)
    assert chunk.shape == (n or 1, policy.config.chunk_size, STATE_DIM) and torch.isfinite(chunk).all()
    policy.reset()
    action = policy.select_action(batch)
    assert action.shape == (n or 1, STATE_DIM) and torch.isfinite(action).all()


def test_each_dtype_means_what_the_docstring_says():
    config = _config()
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    rng = np.random.default_rng(0)
    rgb8 = rng.integers(0, 256, (2, 3, *HW), dtype=np.uint8)
    depth16 = rng.integers(0, 3000, (2, 1, *HW), dtype=np.uint16)
    state = rng.normal(size=(2, STATE_DIM))
    reference = pre(
        {
            RGB: torch.from_numpy(rgb8).float() / 255,
            DEPTH: torch.from_numpy(depth16.astype(np.float32)),
            STATE: torch.from_numpy(state).float(),
            VELOCITY: torch.from_numpy(state).float(),
        }
    )
    variants = [
        {RGB: rgb8, DEPTH: depth16, STATE: state, VELOCITY: state},  # numpy, uint8 / uint16 / float64
        {RGB: torch.from_numpy(rgb8), DEPTH: torch.from_numpy(depth16.astype(np.int32))},
        {RGB: torch.from_numpy(rgb8 / 255).half(), DEPTH: torch.from_numpy(depth16).double()},
        {RGB: np.ascontiguousarray(rgb8[:, ::-1])[:, ::-1], DEPTH: depth16.astype(np.int64)},  # stride < 0
    ]
    for variant in variants:
        batch = pre({STATE: state.astype(np.float32), VELOCITY: state.astype(np.float32), **variant})
        for key in (RGB, DEPTH, STATE, VELOCITY):
            assert batch[key].dtype == torch.float32, key
            assert torch.allclose(batch[key], reference[key], atol=2e-3), key
    unbatched = pre({RGB: rgb8[0], DEPTH: depth16[0], STATE: state[0], VELOCITY: state[0]})
    assert torch.allclose(unbatched[DEPTH], reference[DEPTH][:1])
    assert unbatched[RGB].shape == (1, 3, *HW) and unbatched[STATE].shape == (1, STATE_DIM)


def test_depth_beyond_max_valid_is_imputed_like_a_hole():
    config = _config()
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    depth = np.full((1, 1, *HW), 1000.0)
    depth[..., 0, :3] = [0.0, config.depth_max_valid * 2, 1e38]
    depth[..., 0, 3] = config.depth_max_valid  # still a reading
    out = pre({RGB: np.zeros((1, 3, *HW), np.uint8), DEPTH: depth})[DEPTH]
    assert out[0, 0, 0, :3].tolist() == [0.0, 0.0, 0.0]
    assert out[0, 0, 0, 3] == pytest.approx((config.depth_max_valid - DEPTH_MEAN) / DEPTH_STD)
    with pytest.raises(ValueError, match="depth_max_valid"):
        make_config(depth_max_valid=5.0)


def test_rgb_dtypes_without_a_meaning_are_refused_by_name():
    config = _config()
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    depth = np.full((1, 1, *HW), 1000, np.uint16)
    with pytest.raises(ValueError, match=r"observation\.images\.top.*\[0, 1\].*uint8 or divide by 255"):
        pre({RGB: np.full((1, 3, *HW), 200.0, np.float32), DEPTH: depth})
    nan_rgb = torch.full((1, 3, *HW), 0.5)
    nan_rgb[0, 0, 0, 0] = math.nan
    with pytest.raises(ValueError, match=r"observation\.images\.top.*1 non-finite"):
        pre({RGB: nan_rgb, DEPTH: depth})
    with pytest.raises(TypeError, match=r"observation\.images\.top.*uint8 \(0-255\) or a float"):
        pre({RGB: np.zeros((1, 3, *HW), np.uint16), DEPTH: depth})
    with pytest.raises(TypeError, match=r"observation\.images\.top_depth.*real numbers"):
        pre({RGB: np.zeros((1, 3, *HW), np.uint8), DEPTH: np.zeros((1, 1, *HW), bool)})
    overshoot = np.full((1, 3, *HW), 1.2, np.float32)  # resampling overshoot: clamped, not refused
    assert pre({RGB: overshoot, DEPTH: depth})[RGB].max() == pytest.approx((1.0 - 0.5) / 0.25)


def test_dtype_step_saves_and_loads_with_the_pipeline(tmp_path):
    config = _config()
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    pre.save_pretrained(tmp_path)
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    original = {type(s): s.get_config() for s in pre.steps}
    steps = {type(s): s for s in loaded.steps}
    for cls in (ConvertInputDtypesProcessorStep, ImputeInvalidDepthProcessorStep):
        assert steps[cls].get_config() == original[cls]
    assert steps[ConvertInputDtypesProcessorStep].get_config() == {
        "rgb_keys": [RGB],
        "depth_keys": [DEPTH],
        "other_keys": [STATE, VELOCITY],
        "rgb_range_slack": 0.5,
    }
    obs = {RGB: np.full((3, *HW), 255, np.uint8), DEPTH: np.full((1, *HW), 1100, np.uint16)}
    assert torch.equal(loaded(obs)[DEPTH], pre(obs)[DEPTH])
    assert torch.allclose(loaded(obs)[DEPTH], torch.tensor((1100 - DEPTH_MEAN) / DEPTH_STD))


def _assert_inference_refuses(policy, batch, pattern: str) -> None:
    """Both inference entry points raise ValueError matching `pattern` (queue emptied first)."""
    for call in (policy.predict_action_chunk, policy.select_action):
        policy.reset()
        with pytest.raises(ValueError, match=pattern):
            call(batch)


@pytest.mark.parametrize(
    ("key", "bad_shape", "expected", "hint"),
    [
        (RGB, (1, 3, 50, 66), (3, 48, 64), ""),
        (DEPTH, (1, 1, 50, 66), (1, 48, 64), ""),
        (RGB, (1, 48, 64, 3), (3, 48, 64), "channel-last"),
        (RGB, (3, 48, 64), (3, 48, 64), "no batch axis"),
    ],
)
def test_inference_refuses_frames_of_another_shape(key, bad_shape, expected, hint):
    policy, _ = _setup()
    batch = {
        RGB: torch.zeros(1, 3, *HW),
        DEPTH: torch.zeros(1, 1, *HW),
        STATE: torch.zeros(1, STATE_DIM),
        VELOCITY: torch.zeros(1, STATE_DIM),
    }
    batch[key] = torch.zeros(bad_shape)
    pattern = (
        rf"`{key}`.*\(C, H, W\) = \({', '.join(map(str, expected))}\).*received shape "
        rf"\({', '.join(map(str, bad_shape))}\)\. The policy does not resize.*{hint}"
    )
    _assert_inference_refuses(policy, batch, pattern)


def test_a_policy_trained_at_48x64_refuses_50x66_frames():
    policy, pre = _setup()
    obs = {RGB: np.zeros((3, 50, 66), np.uint8), DEPTH: np.full((1, 50, 66), 1000, np.uint16)}
    batch = pre({**obs, STATE: np.zeros(STATE_DIM), VELOCITY: np.zeros(STATE_DIM)})
    pattern = (
        r"`observation\.images\.top`.*\(3, 48, 64\).*\(1, 3, 50, 66\)\. The policy does not resize.*"
        r"--env\.observation_height=48 --env\.observation_width=64"  # the sim's size flags, for lerobot-eval
    )
    _assert_inference_refuses(policy, batch, pattern)


def test_inference_refuses_integer_frames_and_missing_cameras():
    policy, _ = _setup()
    batch = {RGB: torch.zeros(1, 3, *HW), STATE: torch.zeros(1, STATE_DIM)}
    with pytest.raises(ValueError, match=r"`observation\.images\.top_depth` is missing"):
        policy.predict_action_chunk(batch)
    batch[DEPTH] = torch.zeros(1, 1, *HW)
    batch[RGB] = torch.zeros(1, 3, *HW, dtype=torch.uint8)
    with pytest.raises(TypeError, match=r"`observation\.images\.top` is torch\.uint8.*preprocessor"):
        policy.predict_action_chunk(batch)


def _nan_weight_policy() -> tuple[FocalCVAEPolicy, dict]:
    torch.manual_seed(0)
    config = _config()
    policy = FocalCVAEPolicy(config)
    with torch.no_grad():
        policy.model.action_head.weight[0, 0] = math.nan
    pre, _ = make_focal_cvae_pre_post_processors(config, _stats(config))
    rng = np.random.default_rng(0)
    rgb, depth = _frames(rng, 2, "uint8", "uint16", [])
    batch = pre({RGB: rgb, DEPTH: depth, STATE: np.zeros((2, STATE_DIM)), VELOCITY: np.zeros((2, STATE_DIM))})
    return policy, batch


def test_nan_weights_never_come_out_as_actions():
    policy, batch = _nan_weight_policy()
    pattern = r"non-finite actions.*refusing.*corrupted.*non-finite weights.*model\.action_head\.weight"
    with pytest.raises(RuntimeError, match=pattern):
        policy.predict_action_chunk(batch)
    policy.reset()
    with pytest.raises(RuntimeError, match=pattern):
        policy.select_action(batch)
    assert len(policy._action_queue) == 0  # nothing was queued either


def test_nan_weights_stop_training_with_the_loss_terms():
    policy, batch = _nan_weight_policy()
    batch["action"] = torch.zeros(2, policy.config.chunk_size, STATE_DIM)
    batch["action_is_pad"] = torch.zeros(2, policy.config.chunk_size, dtype=torch.bool)
    policy.train()
    with pytest.raises(RuntimeError, match=r"loss is non-finite.*l1_loss=nan, kld_loss=.*non-finite weights"):
        policy(batch)


def test_non_finite_inputs_are_named_as_the_cause():
    policy, _ = _setup()
    batch = {
        RGB: torch.zeros(1, 3, *HW),
        DEPTH: torch.zeros(1, 1, *HW),
        STATE: torch.full((1, STATE_DIM), math.nan),
        VELOCITY: torch.zeros(1, STATE_DIM),
    }
    with pytest.raises(RuntimeError, match=r"non-finite inputs in \['observation\.state'\]") as err:
        policy.predict_action_chunk(batch)
    assert "non-finite weights" not in str(err.value)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        (
            RGB,
            np.zeros((*HW, 3), np.uint8),
            r"`observation\.images\.top`: expected shape \(B, 3, 48, 64\).*got \(1, 48, 64, 3\)\. It looks channel-last",
        ),
        (
            DEPTH,
            np.full(HW, 900, np.uint16),
            r"`observation\.images\.top_depth`.*got \(48, 64\)\. It has no channel axis",
        ),
        (
            STATE,
            np.zeros(6),
            rf"`observation\.state`: expected shape \(B, {STATE_DIM}\).*got \(1, 6\)\. The policy was trained on {STATE_DIM} values",
        ),
        (
            VELOCITY,
            None,
            r"`observation\.velocity` is missing: the policy was trained with it.*pass them as `observation\.velocity`",
        ),
    ],
)
def test_the_preprocessor_names_a_wrong_input_before_anything_fails_inside(key, value, message):
    # What a robot's control loop hands over: one frame each, numpy, the robot's own layout.
    _, pre = _setup()
    obs = {
        RGB: np.zeros((3, *HW), np.uint8),
        DEPTH: np.full((1, *HW), 900, np.uint16),
        STATE: np.zeros(STATE_DIM),
        VELOCITY: np.zeros(STATE_DIM),
    }
    policy, _ = _setup()
    policy, _ = _setup()
    if value is None:  # missing: the preprocessor passes partial observations; the policy refuses
        del obs[key]
        for call in (policy.predict_action_chunk, policy.select_action):
            policy.reset()
            with pytest.raises(ValueError, match=message):
                call(pre(obs))
    else:
        obs[key] = value
        with pytest.raises(ValueError, match=message):
            pre(obs)
    # The right inputs pass.
    fine = pre(
        {
            RGB: np.zeros((3, *HW), np.uint8),
            DEPTH: np.full((1, *HW), 900, np.uint16),
            STATE: np.zeros(STATE_DIM),
            VELOCITY: np.zeros(STATE_DIM),
        }
    )
    assert fine[RGB].shape == (1, 3, *HW)
