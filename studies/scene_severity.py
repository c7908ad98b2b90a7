"""The severity dial measured on the image: for every perception-deficiency scene and severities 0, 0.25,
0.5, 0.75 and 1, the top camera's first frame after reset over a fixed set of seeds - RGB contrast between
the manipulated objects and the table, mean luminance, and for depth_noise the share of depth pixels
without a measurement. Writes a JSON and a Markdown table (docs/env.md links it).

    MUJOCO_GL=egl python studies/scene_severity.py --output docs/benchmarks/scene_severity
"""

import argparse
import json
from pathlib import Path

import numpy as np

from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.image_stats import (
    invalid_depth_share,
    mean_luminance,
    object_and_table_masks,
    rgb_contrast,
)
from lerobot_focal.envs.phases import TRANSFER_CUBE

SEVERITIES = (0.0, 0.25, 0.5, 0.75, 1.0)


def measure(scene: str, severity: float, seeds: range, height: int, width: int) -> dict:
    """Mean (and spread over seeds) of each statistic of the first frame of `scene` at `severity`."""
    env = AlohaRGBDEnv(TRANSFER_CUBE, scene=scene, severity=severity, height=height, width=width)
    values: dict[str, list[float]] = {"rgb_contrast": [], "mean_luminance": [], "invalid_depth_share": []}
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            rgb = obs["pixels"]["top"]
            objects, table = object_and_table_masks(env, "top")
            values["rgb_contrast"].append(rgb_contrast(rgb, objects, table))
            values["mean_luminance"].append(mean_luminance(rgb))
            values["invalid_depth_share"].append(invalid_depth_share(obs["top_depth"]))
    finally:
        env.close()
    return {key: {"mean": float(np.mean(v)), "std": float(np.std(v))} for key, v in values.items()}


def table(stats: dict) -> str:
    lines = [
        "| scene | severity | RGB contrast, object vs table (0-255) | mean luminance (0-255) | depth without a measurement |",
        "|---|---|---|---|---|",
    ]
    for scene, by_severity in stats.items():
        for severity, s in by_severity.items():
            lines.append(
                f"| {scene} | {severity} | {s['rgb_contrast']['mean']:.1f} | {s['mean_luminance']['mean']:.1f} | "
                f"{100 * s['invalid_depth_share']['mean']:.1f}% |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--seeds", type=int, default=5, help="seeds 100000.. (the evaluation seeds)")
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--width", type=int, default=160)
    args = parser.parse_args()
    seeds = range(100_000, 100_000 + args.seeds)
    stats = {
        scene: {str(s): measure(scene, s, seeds, args.height, args.width) for s in SEVERITIES}
        for scene in SCENES[1:]
    }
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "stats.json").write_text(
        json.dumps(
            {"seeds": [seeds.start, seeds.stop - 1], "size": [args.height, args.width], "stats": stats},
            indent=2,
        )
        + "\n"
    )
    header = (
        f"# The severity dial, measured on the image\n\n"
        f"Top camera, first frame after reset, {args.height}x{args.width}, transfer cube, seeds "
        f"{seeds.start}-{seeds.stop - 1} (means over them). Made by `python studies/scene_severity.py "
        f"--output {args.output}`. RGB contrast: mean over the colour channels of |mean object colour - "
        "mean table colour| (segmentation render). Depth without a measurement includes what lies beyond "
        "the working range (in `normal` too: the share at severity 0).\n\n"
    )
    (args.output / "stats.md").write_text(header + table(stats))
    print(table(stats))


if __name__ == "__main__":
    main()
