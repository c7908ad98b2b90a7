"""Held-out action error of saved checkpoints: a cheap learning signal that needs no simulator.

For a checkpoint and a recording of demonstrations it never trained on, the *normalised action L1* is the
mean absolute difference between the action chunk the policy predicts (z = 0, `predict_action_chunk` in
eval mode) and the demonstrated chunk, both in the units the policy is trained in (the checkpoint's
preprocessor normalises observations and `action` with the training stats), over every non-padded
(frame, chunk step, joint) entry. Frames are every `FRAME_STRIDE`-th frame of the dataset (global index
0, 5, 10, ...; chunks past an episode's end are padded by LeRobot and masked). Data are read exactly as
`lerobot-train` reads them: `LeRobotDataset` with `resolve_delta_timestamps(policy.config, meta)` and
`return_uint8=True`, camera frames then scaled to [0, 1].

With `blank_depth` every `observation.images.<cam>_depth` frame is set to 0 ("no measurement" for the
1-channel mm stream, which focal_cvae's preprocessor imputes, and for the depth-as-RGB code of the ACT
view, `envs.depth_codec`) before the preprocessor. The ratio blanked / normal says how much the policy's
actions depend on depth. `blank_rgb` does the same to every colour camera (a black frame, what the dim and
background_color scenes come close to): how much they depend on colour.

With `batch_statistics` every batch norm normalises with the scored batch's own statistics instead of the
running statistics of training (test-time adaptation, not how a policy is deployed): a gap between a
scene's error with running and with batch statistics is the normalisation, not what the trunk learned
(`studies/batch_norm_statistics.py`).
"""

import re
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from lerobot_focal.bench.run.datasets import repo_id_for
from lerobot_focal.bench.run.measure import load_checkpoint
from lerobot_focal.bench.workdir import FRAME_STRIDE
from lerobot_focal.constants import DEPTH_SUFFIX
from lerobot_focal.video_backend import video_backend

_BATCH_NORMS = (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)


def heldout_frames(num_frames: int, max_frames: int | None = None) -> list[int]:
    """Frame indices scored: every FRAME_STRIDE-th; with `max_frames`, that many spread evenly over them."""
    frames = list(range(0, num_frames, FRAME_STRIDE))
    if max_frames is not None and max_frames < len(frames):
        if max_frames < 1:
            raise ValueError(f"`max_frames` must be positive. Got {max_frames}.")
        picks = np.linspace(0, len(frames) - 1, max_frames).round().astype(int)
        frames = [frames[i] for i in picks]
    return frames


def checkpoint_steps(train_dir: Path, every: int | None = None) -> list[tuple[int, Path]]:
    """(step, pretrained_model folder) of every numbered checkpoint of a `lerobot-train` output, by step;
    with `every`, only the steps that are multiples of it."""
    found = []
    for folder in (Path(train_dir) / "checkpoints").glob("*"):
        model = folder / "pretrained_model"
        if not re.fullmatch(r"\d+", folder.name) or folder.is_symlink() or not model.is_dir():
            continue
        if every is None or int(folder.name) % every == 0:
            found.append((int(folder.name), model))
    return sorted(found)


class HeldoutFrames(NamedTuple):
    """Raw collated batches (what lerobot-train's DataLoader yields: camera frames uint8) and which keys
    are camera frames."""

    batches: list[dict]
    camera_keys: tuple[str, ...]


def load_heldout_frames(
    dataset_root: Path, policy_config, *, max_frames: int | None = None, batch_size: int = 32
) -> HeldoutFrames:
    """The scored frames of `dataset_root`, each with its `chunk_size` future actions and `action_is_pad`."""
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from torch.utils.data import default_collate

    repo_id = repo_id_for(Path(dataset_root))
    meta = LeRobotDatasetMetadata(repo_id, root=dataset_root)
    dataset = LeRobotDataset(
        repo_id,
        root=dataset_root,
        delta_timestamps=resolve_delta_timestamps(policy_config, meta),
        return_uint8=True,  # as lerobot-train reads it; scaled to [0, 1] in `_to_float`
        video_backend=video_backend(),
    )
    frames = heldout_frames(len(dataset), max_frames)
    batches = [
        default_collate([dataset[i] for i in frames[first : first + batch_size]])
        for first in range(0, len(frames), batch_size)
    ]
    return HeldoutFrames(batches, tuple(dataset.meta.camera_keys))


def _to_float(raw: dict, camera_keys: tuple[str, ...]) -> dict:
    """lerobot-train's own step: uint8 camera frames -> float32 in [0, 1] (a new dict; `raw` is kept)."""
    batch = dict(raw)
    for key in camera_keys:
        if key in batch and batch[key].dtype == torch.uint8:
            batch[key] = batch[key].to(dtype=torch.float32) / 255.0
    return batch


def _to_training_mode(module: torch.nn.Module, _inputs) -> None:
    module.train(True)  # returns None: a pre-hook's non-None result would replace the module's input


@contextmanager
def batch_norms_on_batch_statistics(policy: torch.nn.Module) -> Iterator[int]:
    """Inside, every batch norm of `policy` normalises with each batch's own statistics, even after
    `policy.eval()`; on exit the norms' modes and buffers are as they were. Yields their number.

    A forward pre-hook switches each norm to training mode at every call, because `predict_action_chunk`
    puts the whole policy in eval mode itself. In training mode the running statistics move but are not
    used; they are put back on exit.
    """
    norms = [m for m in policy.modules() if isinstance(m, _BATCH_NORMS)]
    saved = [(m.training, {k: v.clone() for k, v in m.named_buffers()}) for m in norms]
    hooks = [m.register_forward_pre_hook(_to_training_mode) for m in norms]
    try:
        yield len(norms)
    finally:
        for hook in hooks:
            hook.remove()
        for m, (training, buffers) in zip(norms, saved, strict=True):
            m.train(training)
            for name, value in buffers.items():
                getattr(m, name).copy_(value)


def _blanked_keys(frames: HeldoutFrames, blank_depth: bool, blank_rgb: bool) -> list[str]:
    blanked = []
    if blank_depth:
        blanked += _streams(frames, depth=True, flag="blank_depth")
    if blank_rgb:
        blanked += _streams(frames, depth=False, flag="blank_rgb")
    return blanked


@torch.no_grad()
def action_l1(
    policy,
    preprocessor,
    frames: HeldoutFrames,
    *,
    blank_depth: bool = False,
    blank_rgb: bool = False,
    batch_statistics: bool = False,
) -> float:
    """Normalised action L1 of `policy` over `frames` (see the module docstring)."""
    blanked = _blanked_keys(frames, blank_depth, blank_rgb)
    policy.eval()
    with batch_norms_on_batch_statistics(policy) if batch_statistics else nullcontext():
        _, sums, counts = _frame_errors(policy, preprocessor, frames, blanked)
    if counts.sum() == 0:
        raise ValueError("No non-padded action to score.")
    return float(sums.sum() / counts.sum())


@torch.no_grad()
def action_l1_by_segment(
    policy,
    preprocessor,
    frames: HeldoutFrames,
    segments: dict[str, tuple[int, int]],
    *,
    blank_depth: bool = False,
    blank_rgb: bool = False,
) -> dict[str, float | None]:
    """`action_l1` over the scored frames whose episode `frame_index` lies in each [start, end) segment
    (e.g. the phases of a scripted demo); None for a segment with no scored frame. The chunk-wide L1 is
    dominated by the long stretches a state-following policy gets right; this shows the short ones (the
    grasp) where it must see the object."""
    blanked = _blanked_keys(frames, blank_depth, blank_rgb)
    policy.eval()
    frame_index, sums, counts = _frame_errors(policy, preprocessor, frames, blanked)
    result: dict[str, float | None] = {}
    for name, (start, end) in segments.items():
        inside = (frame_index >= start) & (frame_index < end)
        count = counts[inside].sum()
        result[name] = float(sums[inside].sum() / count) if count > 0 else None
    return result


def _streams(frames: HeldoutFrames, *, depth: bool, flag: str) -> list[str]:
    keys = [k for k in frames.camera_keys if k.endswith(DEPTH_SUFFIX) == depth]
    if not keys:
        kind = f"a `<cam>{DEPTH_SUFFIX}` stream" if depth else "a colour camera"
        raise ValueError(f"`{flag}` needs {kind}; the held-out cameras are {list(frames.camera_keys)}.")
    return keys


def _frame_errors(
    policy, preprocessor, frames: HeldoutFrames, blanked: list[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per scored frame: its episode frame_index, the summed |error| over its non-padded chunk entries and
    their number (three (frames,) arrays)."""
    indices, sums, counts = [], [], []
    for raw in frames.batches:
        batch = _to_float(raw, frames.camera_keys)
        for key in blanked:
            # 0: "no measurement" for depth (mm or the depth-as-RGB code), a black frame for colour.
            batch[key] = torch.zeros_like(batch[key])
        indices.append(raw["frame_index"].reshape(-1).numpy())
        batch = preprocessor(batch)
        predicted = policy.predict_action_chunk(batch)
        target, valid = batch["action"], ~batch["action_is_pad"]
        if predicted.shape != target.shape:
            raise ValueError(
                f"Predicted chunk {tuple(predicted.shape)} does not match the target {tuple(target.shape)}."
            )
        err = (predicted - target).abs().double() * valid.unsqueeze(-1)  # (b, chunk, action_dim), pads 0
        sums.append(err.sum(dim=(1, 2)).cpu().numpy())
        counts.append((valid.sum(dim=1) * target.shape[-1]).cpu().numpy())
    return np.concatenate(indices), np.concatenate(sums), np.concatenate(counts)


def heldout_action_l1(
    checkpoint: Path,
    dataset_root: Path,
    *,
    blank_depth: bool = False,
    blank_rgb: bool = False,
    max_frames: int | None = None,
    batch_size: int = 32,
    device: str = "cpu",
) -> float:
    """Normalised action L1 of a `pretrained_model` checkpoint on a held-out LeRobotDataset (see module),
    computed on `device`."""
    policy, preprocessor, _ = load_checkpoint(Path(checkpoint), device)
    frames = load_heldout_frames(dataset_root, policy.config, max_frames=max_frames, batch_size=batch_size)
    return action_l1(policy, preprocessor, frames, blank_depth=blank_depth, blank_rgb=blank_rgb)


def offline_curve(
    train_dir: Path,
    dataset_root: Path,
    *,
    reads_depth: bool,
    rgb_blanked: bool = False,
    max_frames: int | None = None,
    batch_size: int = 32,
    scored: dict | None = None,
    every: int | None = None,
    device: str = "cpu",
) -> dict:
    """The held-out action L1 at every saved checkpoint of `train_dir` (`last` is a link to one of them).

    Returns {"steps": [...], "action_l1": [...], "action_l1_depth_blanked": [...]} (None entries when the
    policy reads no depth) and, with `rgb_blanked`, "action_l1_rgb_blanked": the same with every colour
    frame black. That one flags a policy that stopped reading its camera, which the plain L1 cannot see:
    proprioception alone continues a demonstration well, it just cannot find the object. The frames are
    read once and scored by every checkpoint. `scored`, a curve this function returned earlier for the
    same run, keeps its steps' values: lerobot-train writes a checkpoint step once, so a resumed run
    scores only the checkpoints, or the figures (a curve from before `rgb_blanked`), added since. With
    `every`, only the checkpoints at multiples of it are scored. The checkpoints run on `device`.
    """
    checkpoints = checkpoint_steps(train_dir, every)
    if not checkpoints:
        at = f" at a multiple of {every} steps" if every else ""
        raise FileNotFoundError(f"No checkpoints/<step>/pretrained_model{at} under {train_dir}.")
    # The figures scored, as action_l1's blanking flags; the depth column stays None without depth.
    figures: dict[str, dict[str, bool]] = {"action_l1": {}}
    if reads_depth:
        figures["action_l1_depth_blanked"] = {"blank_depth": True}
    if rgb_blanked:
        figures["action_l1_rgb_blanked"] = {"blank_rgb": True}
    columns = ["action_l1", "action_l1_depth_blanked", *(["action_l1_rgb_blanked"] if rgb_blanked else [])]
    known: dict[int, dict[str, float | None]] = {}
    for key in figures:
        for step, value in zip((scored or {}).get("steps", []), (scored or {}).get(key, []), strict=False):
            known.setdefault(step, {})[key] = value
    frames, chunk_size = None, None
    curve: dict[str, list] = {"steps": [], **{key: [] for key in columns}}
    for step, path in checkpoints:
        values = known.get(step, {})
        missing = [key for key in figures if values.get(key) is None]
        if missing:
            policy, preprocessor, _ = load_checkpoint(path, device)
            if frames is None or policy.config.chunk_size != chunk_size:
                chunk_size = policy.config.chunk_size
                frames = load_heldout_frames(
                    dataset_root, policy.config, max_frames=max_frames, batch_size=batch_size
                )
            values = {**values, **{k: action_l1(policy, preprocessor, frames, **figures[k]) for k in missing}}
        curve["steps"].append(step)
        for key in columns:
            curve[key].append(values.get(key))
    return curve
