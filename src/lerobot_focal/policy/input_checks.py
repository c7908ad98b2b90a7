"""What `FocalCVAEPolicy` checks around the network: the input contract, and no non-finite output.

- Inference: every camera the network reads is a float (B, C, H, W) tensor with the configured (C, H, W);
  the policy does not resize, so a wrong shape is refused with a hint (no batch axis, channel-last).
- Training: the action chunk has the configured action width; every depth map matches its RGB frame.
- Both: non-finite actions or a non-finite loss are refused (RuntimeError), with a diagnosis of the
  likely cause (non-finite weights, non-finite inputs, or an overflow).

Nothing here changes a tensor; every check raises or returns None.
"""

import math

import torch
from torch import Tensor, nn


def check_camera_frames(batch: dict[str, Tensor], expected_shapes: dict[str, tuple[int, ...]]) -> None:
    """Every camera the network reads must be a float (B, C, H, W) tensor with the configured (C, H, W).

    Args:
        batch: the observation batch.
        expected_shapes: camera key -> configured (C, H, W).

    Raises:
        ValueError: a camera is missing or has another shape. TypeError: not a tensor, or not float.
    """
    for key, expected in expected_shapes.items():
        if key not in batch:
            raise ValueError(
                f"`{key}` is missing from the batch: the policy was configured with it, shape (C, H, W) "
                f"= {expected}. Got keys {sorted(batch)}."
            )
        value = batch[key]
        if not isinstance(value, Tensor):
            raise TypeError(
                f"`{key}` must be a torch.Tensor (B, C, H, W). Got {type(value).__name__}: pass "
                "observations through the policy's preprocessor, which converts numpy arrays and dtypes."
            )
        got = tuple(value.shape)
        if value.ndim != 4 or got[1:] != expected:
            hint = ""
            if got == expected:
                hint = " It has no batch axis: add one (x[None]) or use the policy's preprocessor."
            elif value.ndim == 4 and got[1:] == (*expected[1:], expected[0]):
                hint = " It looks channel-last (B, H, W, C): permute it to (B, C, H, W)."
            raise ValueError(
                f"`{key}`: the policy was configured for frames of shape (C, H, W) = {expected}, expected "
                f"a batch (B, {', '.join(map(str, expected))}); received shape {got}. The policy does not "
                f"resize: resize or crop the camera frames to {expected[1]}x{expected[2]}, or train at "
                f"the camera's resolution; in simulation, render at the recording's size "
                f"(lerobot-eval --env.observation_height={expected[1]} --env.observation_width={expected[2]})."
                f"{hint}"
            )
        if not value.is_floating_point():
            raise TypeError(
                f"`{key}` is {value.dtype}; the network takes normalised float frames. Pass observations "
                "through the policy's preprocessor: it converts uint8 RGB and integer depth, imputes "
                "invalid depth and normalises."
            )


def check_inputs(
    observation: dict,
    expected: dict[str, tuple[int, ...]],
    depth_keys: tuple[str, ...] = (),
    *,
    require_all: bool = True,
) -> None:
    """Every input the policy was trained with has shape (B, *its trained shape), checked before any step
    that would fail on it deep inside (LeRobot's normaliser broadcasts against the trained shape).

    Args:
        observation: the batched observation (tensors, after dtype conversion and batching).
        expected: input key -> its trained shape ((C, H, W) for a camera, (D,) for state and velocity).
        depth_keys: the keys among them that are depth maps ((1, H, W)).
        require_all: a missing key is an error (the policy's inference); False checks the keys given
            (the preprocessor, which also serves partial observations).

    Raises:
        ValueError naming the key, the expected shape, the shape given and the fix.
    """
    for key, shape in expected.items():
        if key not in observation and not require_all:
            continue
        if key not in observation:
            fix = (
                " The policy was trained with joint velocities: pass them as `observation.velocity`, or "
                "train a policy without them."
                if key.endswith("velocity")
                else ""
            )
            raise ValueError(
                f"`{key}` is missing: the policy was trained with it, shape {shape}. Got the keys "
                f"{sorted(k for k in observation if k.startswith('observation'))}.{fix}"
            )
        got = tuple(getattr(observation[key], "shape", ()))
        if len(got) == len(shape) + 1 and got[1:] == shape:
            continue
        if len(shape) == 3 and len(got) == 4 and got[1] == shape[0] and got[2:] != shape[1:][::-1]:
            # Another frame size: nothing fails on it before the policy, whose own check says how to
            # render or record at the trained size.
            continue
        if len(shape) == 3 and key in depth_keys and got[-2:] == shape[1:] and len(got) in (2, 3):
            fix = "It has no channel axis: a depth map is (1, H, W); add it (x[None] for one frame)."
        elif len(shape) == 3 and len(got) in (3, 4) and got[-3:] == (*shape[1:], shape[0]):
            fix = "It looks channel-last (H, W, C): permute it to (C, H, W)."
        elif len(shape) == 3:
            fix = (
                f"The policy does not resize: give frames of {shape[1]}x{shape[2]}, as it was trained "
                "(resize or crop the camera, or train at its resolution)."
            )
        else:
            fix = (
                f"The policy was trained on {shape[0]} values (the dataset's joints); give the same "
                "joints in the same order, or train on this robot's data."
            )
        raise ValueError(
            f"`{key}`: expected shape (B, {', '.join(map(str, shape))}) or {shape} for one frame; got "
            f"{got}. {fix}"
        )


def check_depth_matches_rgb(batch: dict[str, Tensor], depth_of: dict[str, str | None]) -> None:
    """Each depth map (B, 1, H, W) must have the H, W of its RGB frame; ValueError if not.

    Args:
        depth_of: RGB key -> its depth key, or None for an RGB-only camera.
    """
    for rgb_key, depth_key in depth_of.items():
        if depth_key is None:
            continue
        rgb, depth = batch[rgb_key], batch[depth_key]
        if depth.shape[-2:] != rgb.shape[-2:] or depth.shape[-3] != 1:
            raise ValueError(
                f"`{depth_key}` must be (B, 1, H, W) with the H, W of `{rgb_key}` {tuple(rgb.shape)}. "
                f"Got {tuple(depth.shape)}."
            )


def check_action_chunk(
    batch: dict[str, Tensor], *, action_key: str, chunk_size: int, action_dim: int
) -> None:
    """The training batch must hold `action_key` (B, chunk_size, action_dim); ValueError if not."""
    if action_key not in batch or batch[action_key].shape[-1] != action_dim:
        found = tuple(batch[action_key].shape) if action_key in batch else f"no `{action_key}` key"
        raise ValueError(f"`{action_key}` must be (B, chunk_size={chunk_size}, {action_dim}). Got {found}.")


def refuse_non_finite_actions(actions: Tensor, *, policy: nn.Module, batch: dict[str, Tensor]) -> None:
    """RuntimeError, with `diagnose_non_finite`, if any predicted action is NaN or inf."""
    if not bool(torch.isfinite(actions).all()):
        bad = int((~torch.isfinite(actions)).sum())
        raise RuntimeError(
            f"focal_cvae predicted non-finite actions ({bad} of {actions.numel()} values NaN/inf); "
            f"refusing to return them. {diagnose_non_finite(policy, batch)}"
        )


def refuse_non_finite_loss(
    loss_terms: dict[str, float], *, weights: dict[str, float], policy: nn.Module, batch: dict
) -> None:
    """RuntimeError naming the loss terms, their weights and `diagnose_non_finite` if a term is NaN or inf.

    The loss is a weighted sum of the terms, so it is finite exactly when they are (with finite weights);
    the terms are Python floats already fetched for logging, so the check costs no device sync.
    """
    values = [*loss_terms.values(), *weights.values()]
    if not all(math.isfinite(value) for value in values):
        terms = ", ".join(f"{name}={value}" for name, value in loss_terms.items())
        weighting = ", ".join(f"{name}={value}" for name, value in weights.items())
        raise RuntimeError(
            f"focal_cvae training loss is non-finite: {terms} ({weighting}). "
            f"{diagnose_non_finite(policy, batch)}"
        )


def diagnose_non_finite(policy: nn.Module, batch: dict[str, Tensor]) -> str:
    """Which of the likely causes of a non-finite output holds: non-finite weights, or inputs."""
    bad_weights = [
        name
        for name, tensor in (*policy.named_parameters(), *policy.named_buffers())
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())
    ]
    bad_inputs = [
        key
        for key, value in batch.items()
        if isinstance(value, Tensor) and value.is_floating_point() and not bool(torch.isfinite(value).all())
    ]
    causes = "Likely causes: corrupted (NaN/inf) weights, or non-finite inputs."
    found = []
    if bad_weights:
        found.append(
            f"Detected non-finite weights in {len(bad_weights)} tensor(s), e.g. {bad_weights[:3]}: the "
            "checkpoint is corrupted or training diverged; load a clean checkpoint."
        )
    if bad_inputs:
        found.append(
            f"Detected non-finite inputs in {sorted(bad_inputs)}: check the sensors and the "
            "preprocessor (it imputes invalid depth; RGB, state and velocity must be finite)."
        )
    if not found:
        found.append(
            "Weights and inputs are all finite, so the network overflowed: inputs far outside the "
            "training range (wrong units or normalisation?)."
        )
    return " ".join([causes, *found])
