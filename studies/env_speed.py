"""Steps per second of stock gym-aloha and of `aloha_rgbd`, measured in one run on this machine.

Stock gym-aloha renders `top`, `angle` and `front_close` at 480x640 on every step whatever the
observation size; `aloha_rgbd` renders only its configured cameras at the configured size, colour and
depth from one pass. Both step the same physics with the same actions (hold the start pose plus small
noise, so the arms move).

    MUJOCO_GL=egl python studies/env_speed.py                      # 120x160, top, RGB-D
    python studies/env_speed.py --height 480 --width 640 --json outputs/env_speed.json
"""

import argparse
import json
import time
from pathlib import Path

import gym_aloha  # noqa: F401, I001  (registers the stock gym ids)
import gymnasium as gym
import numpy as np

import lerobot_focal.envs.headless_gl  # noqa: F401  (EGL on a headless machine, before MuJoCo loads)
from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv

ACTION_NOISE_RAD = 0.02


def steps_per_second(env: gym.Env, steps: int, *, warmup: int = 3, seed: int = 0) -> float:
    """Time `steps` env steps after `warmup` untimed ones (GL context creation, caches)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    hold = np.asarray(obs["agent_pos"], dtype=np.float32)
    for _ in range(warmup):
        env.step(hold)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(hold + rng.normal(0, ACTION_NOISE_RAD, hold.shape).astype(np.float32))
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--task", default="AlohaTransferCube-v0", choices=["AlohaTransferCube-v0", "AlohaInsertion-v0"]
    )
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--cameras", nargs="+", default=["top"])
    parser.add_argument("--scene", default="normal")
    parser.add_argument(
        "--stock-steps", type=int, default=20, help="stock gym-aloha takes ~0.3 s a step here"
    )
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers to this file")
    args = parser.parse_args()

    stock = gym.make(
        f"gym_aloha/{args.task}",
        obs_type="pixels_agent_pos",
        observation_height=args.height,
        observation_width=args.width,
        disable_env_checker=True,  # as LeRobot makes it; the checker's per-step warnings cost time
    )
    size = {"scene": args.scene, "cameras": tuple(args.cameras), "height": args.height, "width": args.width}
    rgbd = AlohaRGBDEnv(args.task, **size)
    physics_only = AlohaRGBDEnv(args.task, **size, render_observations=False)
    try:
        results = {
            "stock gym-aloha (3 x 480x640 RGB)": steps_per_second(stock, args.stock_steps),
            f"aloha_rgbd ({'+'.join(args.cameras)} {args.height}x{args.width} RGB-D)": steps_per_second(
                rgbd, args.steps
            ),
            "aloha_rgbd physics only (render_observations=False)": steps_per_second(physics_only, args.steps),
        }
    finally:
        stock.close()
        rgbd.close()
        physics_only.close()

    names = list(results)
    ratio = results[names[1]] / results[names[0]]
    print(f"task {args.task}, scene {args.scene}")
    print(f"{'env':<55} {'steps/s':>9} {'ms/step':>9}")
    for name, rate in results.items():
        print(f"{name:<55} {rate:>9.1f} {1000 / rate:>9.1f}")
    print(f"aloha_rgbd / stock: {ratio:.1f}x")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"task": args.task, "scene": args.scene, "steps_per_s": results, "speedup": ratio}
        args.json.write_text(json.dumps(payload, indent=2))


if __name__ == "__main__":
    main()
