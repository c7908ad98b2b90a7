"""Render every `aloha_rgbd` scene of both tasks into one PNG: RGB and colour-mapped depth side by side.

Rows are `normal` and every other scene at severity 0.5 and 1.0, columns are (transfer cube RGB, depth, insertion RGB, depth) at the first step of the
same seed. Depth uses one colour scale for the whole sheet; black = 0 = no measurement.

    MUJOCO_GL=egl python scripts/render_scene_sheet.py --out docs/scenes.png
"""

import argparse
import sys
from pathlib import Path

import matplotlib  # noqa: I001

import lerobot_focal.envs.headless_gl  # noqa: F401  (EGL on a headless machine, before MuJoCo loads)

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv  # noqa: E402
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES, depth_key  # noqa: E402
from lerobot_focal.envs.phases import TASKS  # noqa: E402


def colour_depth(depth_mm: np.ndarray, low_mm: float, high_mm: float) -> np.ndarray:
    """(H, W, 1) uint16 mm -> (H, W, 3) float RGB with the turbo map; invalid (0) pixels black."""
    depth = depth_mm[..., 0].astype(np.float64)
    rgb = plt.get_cmap("turbo")(np.clip((depth - low_mm) / (high_mm - low_mm), 0, 1))[..., :3]
    rgb[depth == 0] = 0.0
    return rgb


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("docs/scenes.png"))
    parser.add_argument("--camera", default="top")
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rows = [("normal", 1.0)] + [(scene, severity) for scene in SCENES[1:] for severity in (0.5, 1.0)]
    frames = {}
    for task in TASKS:
        for scene, severity in rows:
            env = AlohaRGBDEnv(
                task,
                scene=scene,
                severity=severity,
                cameras=(args.camera,),
                height=args.height,
                width=args.width,
            )
            obs, _ = env.reset(seed=args.seed)
            frames[task, scene, severity] = (obs["pixels"][args.camera], obs[depth_key(args.camera)])
            env.close()
    valid = np.concatenate([d[d > 0] for _, d in frames.values()])
    low, high = np.percentile(valid, [1, 99])

    fig, axes = plt.subplots(len(rows), 2 * len(TASKS), figsize=(4 * 2 * len(TASKS), 3.1 * len(rows)))
    for row, (scene, severity) in enumerate(rows):
        name = scene if scene == "normal" else f"{scene} at {severity:g}"
        for t, task in enumerate(TASKS):
            rgb, depth = frames[task, scene, severity]
            axes[row, 2 * t].imshow(rgb)
            axes[row, 2 * t + 1].imshow(colour_depth(depth, low, high))
            axes[row, 2 * t].set_title(f"{task} / {name}: RGB", fontsize=9)
            axes[row, 2 * t + 1].set_title(f"{name}: depth {low:.0f}-{high:.0f} mm", fontsize=9)
    for ax in axes.flat:
        ax.set_axis_off()
    fig.suptitle(f"aloha_rgbd scenes, camera {args.camera}, {args.height}x{args.width}, seed {args.seed}")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=72)
    sys.stdout.write(f"wrote {args.out}\n")


if __name__ == "__main__":
    main()
