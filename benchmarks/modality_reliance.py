"""How much does a checkpoint's held-out error depend on its colour and its depth cameras?

Scores a checkpoint's held-out action L1 (as `lerobot_focal.bench.offline`, z = 0) as recorded, with every
depth stream blanked ("no measurement") and with every colour camera blanked (black frames). A policy
whose error does not rise without colour does not use its camera; in the dim and background_color scenes
the colour image is nearly black, so "RGB blanked" is close to the error it makes there.

    python benchmarks/modality_reliance.py <checkpoint>/pretrained_model [...] --heldout <dataset>
"""

import argparse
from pathlib import Path

from lerobot_focal.bench.measure import load_checkpoint
from lerobot_focal.bench.offline import action_l1, load_heldout_frames
from lerobot_focal.constants import DEPTH_SUFFIX


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+", help="pretrained_model folders")
    parser.add_argument("--heldout", type=Path, required=True, help="held-out LeRobotDataset root")
    parser.add_argument("--max-frames", type=int, default=200)
    args = parser.parse_args()
    print("| checkpoint | held-out L1 | depth blanked | RGB blanked |\n|---|---|---|---|")
    for checkpoint in args.checkpoints:
        policy, preprocessor, _ = load_checkpoint(checkpoint)
        frames = load_heldout_frames(args.heldout, policy.config, max_frames=args.max_frames)
        l1 = action_l1(policy, preprocessor, frames)
        cells = []
        for flag in ("blank_depth", "blank_rgb"):
            has = any(k.endswith(DEPTH_SUFFIX) == (flag == "blank_depth") for k in frames.camera_keys)
            blanked = action_l1(policy, preprocessor, frames, **{flag: True}) if has else None
            cells.append("-" if blanked is None else f"{blanked:.4f} ({blanked / l1:.2f}x)")
        print(f"| {checkpoint} | {l1:.4f} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
