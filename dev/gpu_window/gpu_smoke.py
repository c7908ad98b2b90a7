"""The first check of an installed wheel set (`dev/gpu_window/gpu_window.sh --phase install` runs it once
every carry is installed): what the window needs imports, the RGB-D env renders and a small focal_cvae trains.

    python3 dev/gpu_window/gpu_smoke.py [--device cuda]

It imports lerobot, lerobot_focal, gym_aloha and mujoco and says where each was loaded from; builds the
`aloha_rgbd` env once at the smoke preset's size (MuJoCo through `MUJOCO_GL`, EGL unless set), resets it
and takes one step; builds the smoke preset's focal_cvae with that env's features and runs one training
step and one action chunk on `--device` (default: cuda when torch sees a GPU, else cpu). Exit 0 when all
of it ran; otherwise the error, exit 1.
"""

import argparse
import importlib
import os
import sys
import time


def say(line: str, stream=sys.stdout) -> None:
    stream.write(f"gpu_smoke: {line}\n")
    stream.flush()


def check_imports() -> None:
    """Import what the window runs and print each module's version and origin."""
    for name in ("torch", "numpy", "lerobot", "lerobot_focal", "gym_aloha", "mujoco", "dm_control", "av"):
        module = importlib.import_module(name)
        say(f"{name} {getattr(module, '__version__', '')} from {os.path.dirname(module.__file__)}")


def check_env() -> dict:
    """Build the aloha_rgbd env once, reset and step it; returns the env config's policy features."""
    import numpy as np
    from lerobot.envs.utils import env_to_policy_features

    from lerobot_focal.bench.presets import SMOKE
    from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig

    config = AlohaRGBDEnvConfig(observation_height=SMOKE.height, observation_width=SMOKE.width)
    start = time.perf_counter()
    env = config.create_envs(1, use_async_envs=False)[config.type][0]
    try:
        observation, _ = env.reset(seed=0)
        env.step(np.zeros((1, *env.single_action_space.shape), dtype=np.float32))
    finally:
        env.close()
    shapes = {key: getattr(value, "shape", "...") for key, value in observation.items()}
    say(
        f"aloha_rgbd env (MUJOCO_GL={os.environ.get('MUJOCO_GL')}) reset and stepped in "
        f"{time.perf_counter() - start:.1f} s; observation {shapes}"
    )
    return env_to_policy_features(config)


def check_policy(features: dict, device: str) -> None:
    """The smoke preset's focal_cvae on `device`: one training step (forward, backward, AdamW) and one
    action chunk."""
    import torch
    from lerobot.configs import FeatureType

    from lerobot_focal.bench.contenders import get_contender
    from lerobot_focal.bench.presets import SMOKE
    from lerobot_focal.bench.run.cost import synthetic_batch
    from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
    from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy

    config = FocalCVAEConfig(**{**get_contender("focal_cvae").policy_fields(SMOKE), "device": device})
    config.input_features = {k: f for k, f in features.items() if f.type is not FeatureType.ACTION}
    config.output_features = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    policy = FocalCVAEPolicy(config).to(device)
    batch = {k: v.to(device) for k, v in synthetic_batch(config, 2, with_action=True).items()}
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    start = time.perf_counter()
    loss, _ = policy.forward(batch)
    loss.backward()
    optimizer.step()
    policy.eval()
    with torch.no_grad():
        chunk = policy.predict_action_chunk(
            {k: v[:1] for k, v in batch.items() if not k.startswith("action")}
        )
    if not (torch.isfinite(loss) and torch.isfinite(chunk).all()):
        raise RuntimeError(
            f"The smoke preset's focal_cvae gave a non-finite loss {loss.item()} or action chunk."
        )
    say(
        f"the smoke preset's focal_cvae on {device}: a training step (loss {loss.item():.3f}) and an action "
        f"chunk {tuple(chunk.shape)} in {time.perf_counter() - start:.1f} s"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", choices=["cuda", "cpu"], default=None, help="default: cuda if available")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        check_imports()
        import torch

        device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
        if device == "cuda":
            say(f"GPU {torch.cuda.get_device_name()}")
        check_policy(check_env(), device)
    except Exception as error:  # the window's install phase reports any failure, then stops
        say(f"error: {type(error).__name__}: {error}", sys.stderr)
        return 1
    say("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
