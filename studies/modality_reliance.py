"""How much does a checkpoint's held-out error depend on its colour and its depth cameras?

Scores a checkpoint's held-out action L1 (as `lerobot_focal.bench.run.offline`, z = 0) as recorded, with every
depth stream blanked ("no measurement") and with every colour camera blanked (black frames). A policy
whose error does not rise without colour does not use its camera; in the dim and background_color scenes
the colour image is nearly black, so "RGB blanked" is close to the error it makes there.

With `--by-segment` the same figures are given per segment of a transfer-cube demo
(`demos.scripted_policy.TRANSFER_CUBE_SEGMENTS`): only "reach" and "grasp" depend on where the cube lies,
so a policy that cannot see it should lose there, however well its episode-wide L1 reads.

    python studies/modality_reliance.py <checkpoint>/pretrained_model [...] --heldout <dataset>
    python studies/modality_reliance.py <checkpoint>/pretrained_model [...] --heldout <dataset> --by-segment
"""

import argparse
from pathlib import Path

from lerobot_focal.bench.run.measure import load_checkpoint
from lerobot_focal.bench.run.offline import action_l1_by_segment, load_heldout_frames
from lerobot_focal.constants import DEPTH_SUFFIX
from lerobot_focal.demos.scripted_policy import TRANSFER_CUBE_SEGMENTS

WHOLE = {"all": (0, 10**9)}


def _cell(value: float | None, reference: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.4f}" if reference is None else f"{value:.4f} ({value / reference:.2f}x)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+", help="pretrained_model folders")
    parser.add_argument("--heldout", type=Path, required=True, help="held-out LeRobotDataset root")
    parser.add_argument(
        "--max-frames", type=int, default=200, help="frames scored, spread evenly (0: every 5th frame)"
    )
    parser.add_argument("--by-segment", action="store_true", help="one row per transfer-cube demo segment")
    args = parser.parse_args()
    segments = {**TRANSFER_CUBE_SEGMENTS, **WHOLE} if args.by_segment else WHOLE
    print("| checkpoint | segment | held-out L1 | depth blanked | RGB blanked |\n|---|---|---|---|---|")
    for checkpoint in args.checkpoints:
        policy, preprocessor, _ = load_checkpoint(checkpoint)
        frames = load_heldout_frames(args.heldout, policy.config, max_frames=args.max_frames or None)
        l1 = action_l1_by_segment(policy, preprocessor, frames, segments)
        blanked = {}
        for flag in ("blank_depth", "blank_rgb"):
            has = any(k.endswith(DEPTH_SUFFIX) == (flag == "blank_depth") for k in frames.camera_keys)
            blanked[flag] = (
                action_l1_by_segment(policy, preprocessor, frames, segments, **{flag: True}) if has else {}
            )
        for name in segments:
            cells = [_cell(blanked[flag].get(name), l1[name]) for flag in ("blank_depth", "blank_rgb")]
            print(
                f"| {checkpoint} | {name} | {_cell(l1[name], None)} | {cells[0]} | {cells[1]} |", flush=True
            )


if __name__ == "__main__":
    main()
