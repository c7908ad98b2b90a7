"""Is a focal_cvae checkpoint's error in another scene its batch norms' running statistics?

Scores a checkpoint's held-out action L1 (as `lerobot_focal.bench.run.offline`, z = 0) on held-out recordings,
once with its batch norms on the running statistics of training (as deployed) and once on each batch's
own statistics (test-time adaptation; the running statistics are not changed). A gap that closes with
batch statistics is the normalisation, not what the trunk has learned.

    python studies/batch_norm_statistics.py <checkpoint>/pretrained_model <heldout dataset> [...]
"""

import argparse
from pathlib import Path

import torch

from lerobot_focal.bench.run.measure import load_checkpoint
from lerobot_focal.bench.run.offline import action_l1, load_heldout_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("datasets", type=Path, nargs="+", help="held-out LeRobotDataset roots")
    parser.add_argument("--max-frames", type=int, default=200)
    parser.add_argument("--batch-size", type=int, default=40)
    args = parser.parse_args()
    policy, preprocessor, _ = load_checkpoint(args.checkpoint)
    if not any(isinstance(m, torch.nn.BatchNorm2d) for m in policy.modules()):
        raise SystemExit(f"{args.checkpoint} has no trainable batch norm (backbone_norm=batch_norm).")
    print("| held-out data | running statistics | batch statistics |\n|---|---|---|")
    for root in args.datasets:
        frames = load_heldout_frames(
            root, policy.config, max_frames=args.max_frames, batch_size=args.batch_size
        )
        running = action_l1(policy, preprocessor, frames)
        adapted = action_l1(policy, preprocessor, frames, batch_statistics=True)
        print(f"| {root.name} | {running:.4f} | {adapted:.4f} |", flush=True)


if __name__ == "__main__":
    main()
