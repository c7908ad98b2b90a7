r"""Where the time of a `lerobot-eval` episode goes: env physics, rendering, LeRobot's processors, the policy.

Runs LeRobot's own `lerobot-eval` under cProfile on a trained checkpoint (one in-process env, batch 1, the
bench's flags), and splits the rollout's time by the functions that own it. With `--before-src`, the same
evaluation also runs on another source tree of this project (a `git worktree` of an earlier commit), the
two interleaved, so that a change to the eval path is measured before and after in one run:

    git worktree add /tmp/before <commit>
    python studies/eval_profile.py --checkpoint <run>/checkpoints/002000/pretrained_model \
        --before-src /tmp/before/src --rounds 2 --json docs/benchmarks/efficiency/eval_profile.json
"""

import argparse
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# (label, file suffix, function name): cumulative time of that function.
PARTS = (
    ("env step", "aloha_rgbd_env.py", "step"),
    ("rendering", "aloha_rgbd_env.py", "render_images"),
    ("policy", "modeling_focal_cvae.py", "select_action"),
    ("policy", "modeling_act.py", "select_action"),
    ("processors", "pipeline.py", "__call__"),
)


def profile_once(
    checkpoint: Path, src: Path, episodes: int, height: int, width: int, scene: str, extra: list[str]
) -> dict:
    """One `lerobot-eval` run under cProfile with `src` first on the path; seconds per part per episode."""
    with tempfile.TemporaryDirectory() as tmp:
        prof = Path(tmp) / "eval.prof"
        config = json.loads((checkpoint / "config.json").read_text())
        env_flags = [
            "--env.type=aloha_rgbd",
            "--env.task=AlohaTransferCube-v0",
            f"--env.scene={scene}",
            f"--env.observation_height={height}",
            f"--env.observation_width={width}",
        ]
        # ACT + depth reads depth as a 3-channel image, as the bench evaluates it.
        depth_keys = [k for k in config["input_features"] if k.endswith("_depth")]
        if config["type"].startswith("act") and depth_keys:
            env_flags.append("--env.depth_as_rgb=true")
        cmd = [
            sys.executable,
            "-m",
            "cProfile",
            "-o",
            str(prof),
            str(BIN / "lerobot-eval"),
            f"--policy.path={checkpoint}",
            "--policy.device=cpu",
            "--policy.use_amp=false",
            *env_flags,
            f"--eval.n_episodes={episodes}",
            "--eval.batch_size=1",
            "--eval.use_async_envs=false",
            f"--output_dir={Path(tmp) / 'out'}",
            *extra,
        ]
        env = dict(os.environ, PYTHONPATH=str(src), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - start
        if proc.returncode:
            raise SystemExit(f"lerobot-eval failed ({src}):\n{proc.stderr[-3000:]}")
        stats = pstats.Stats(str(prof)).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    seconds: dict[str, float] = {}
    for label, suffix, name in PARTS:
        for (file, _, func), (_, _, _, cumtime, _) in stats.items():
            if file.endswith(suffix) and func == name:
                seconds[label] = seconds.get(label, 0.0) + cumtime
    if "rendering" in seconds and "env step" in seconds:
        seconds["physics and the rest of env step"] = seconds["env step"] - seconds["rendering"]
    per_episode = {label: value / episodes for label, value in seconds.items()}
    # The whole lerobot-eval process (imports, env and policy start-up, the episodes), under cProfile.
    return {**per_episode, "lerobot-eval process (all episodes, with start-up)": wall}


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--checkpoint", type=Path, required=True, help="a pretrained_model folder")
    parser.add_argument("--before-src", type=Path, default=None, help="src/ of an earlier tree to compare")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=1, help="runs per tree (interleaved; median)")
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--scene", default="normal")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--before-flags",
        nargs="*",
        default=[],
        help="lerobot-eval flags for the earlier tree only, e.g. its defaults that a checkpoint saved by the "
        "later tree overrides (--policy.track_modality_attention=true)",
    )
    args = parser.parse_args()
    if not (args.checkpoint / "config.json").is_file():
        raise SystemExit(
            f"--checkpoint must be a pretrained_model folder with a config.json. Got {args.checkpoint}."
        )
    trees = {"after": REPO / "src"}
    if args.before_src is not None:
        if not (args.before_src / "lerobot_focal").is_dir():
            raise SystemExit(
                f"--before-src must be a src/ folder holding lerobot_focal. Got {args.before_src}."
            )
        trees = {"before": args.before_src, "after": REPO / "src"}
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    for _ in range(args.rounds):
        for name, src in trees.items():
            extra = args.before_flags if name == "before" else []
            runs[name].append(
                profile_once(args.checkpoint, src, args.episodes, args.height, args.width, args.scene, extra)
            )
            print(f"{name}: {runs[name][-1]}", flush=True)
    medians = {
        name: {label: statistics.median(r[label] for r in rs) for label in rs[0]} for name, rs in runs.items()
    }
    labels = list(medians["after"])
    print(f"\nseconds per episode, {args.checkpoint}")
    print("| part | " + " | ".join(trees) + (" | after / before |" if "before" in trees else " |"))
    for label in labels:
        row = [f"{medians[name].get(label, float('nan')):.2f}" for name in trees]
        ratio = ""
        if "before" in trees and medians["before"].get(label):
            ratio = f" | {medians['after'][label] / medians['before'][label]:.2f}x"
        print(f"| {label} | " + " | ".join(row) + ratio + " |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "checkpoint": str(args.checkpoint),
            "trees": {k: str(v) for k, v in trees.items()},
            "before_flags": args.before_flags,
        }
        args.json.write_text(json.dumps({**payload, "runs": runs, "median": medians}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
