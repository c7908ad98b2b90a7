"""Regenerate the env presets in configs/env/ from `AlohaRGBDEnvConfig`'s defaults.

python scripts/generate_env_presets.py [--out configs/env]
"""

import argparse
import sys
from pathlib import Path

from lerobot_focal.envs.env_presets import write_presets

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=REPO / "configs" / "env")
    args = parser.parse_args()
    written, stale = write_presets(args.out)
    sys.stdout.write(f"{len(written)} preset(s) written to {args.out}\n")
    for path in stale:
        sys.stdout.write(f"not generated (left in place; delete it if it is not yours): {path}\n")


if __name__ == "__main__":
    main()
