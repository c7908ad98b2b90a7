"""In-process measurements of the trained checkpoints: cost (Table 7) and modality attention (Fig. 5).

Both load checkpoints exactly as `lerobot-eval --policy.path` does; the attention episode runs through
LeRobot's own `rollout` with its per-step policy callback, so observations reach the policy through the
same env and policy processors as in the evaluation.
"""

import dataclasses
from pathlib import Path

import numpy as np
import torch

from lerobot_focal.bench.run.cost import inference_cost, train_step_time


def load_checkpoint(path: Path, device: str = "cpu", **config_overrides):
    """(policy, preprocessor, postprocessor) from a `pretrained_model` folder, on `device` (the CPU unless
    told otherwise: the measurements here time the CPU).

    Args:
        path: the `pretrained_model` folder.
        device: where the policy and the preprocessor's tensors go ("cpu", "cuda").
        **config_overrides: fields of the saved config to replace before the policy is built (checked
            by the config as any other value), e.g. `n_action_steps=1`: the policy's `reset()` sizes its
            action queue from it.

    Raises:
        TypeError: an override names no field of the checkpoint's config.
    """
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    config = PreTrainedConfig.from_pretrained(path)
    config = dataclasses.replace(config, device=device, **config_overrides)
    policy = get_policy_class(config.type).from_pretrained(path, config=config)
    pre, post = make_pre_post_processors(
        config, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": device}}
    )
    return policy, pre, post


def measure_cost(checkpoint: Path, batch_size: int, repeats: int = 5) -> dict[str, float]:
    """Params, GFLOPs, median latency at batch 1 and median train step at `batch_size`, on the CPU."""
    policy, _, _ = load_checkpoint(checkpoint)
    cost = inference_cost(policy, repeats)
    cost["train_step_s"] = train_step_time(policy, batch_size)
    return cost


def attention_episode(checkpoint: Path, env_config, seed: int = 100000) -> dict:
    """One episode of a focal_cvae checkpoint, the model queried every step (n_action_steps = 1).

    Returns per step the depth share of the decoder's cross-attention (all rows, and active rows only),
    the uniform share for the token counts, and the env reward.
    """
    from lerobot.scripts.lerobot_eval import rollout

    # Query the model at every step so the share is known per step; one action of each chunk is used.
    policy, pre, post = load_checkpoint(checkpoint, n_action_steps=1, track_modality_attention=True)
    if policy.config.type != "focal_cvae" or not policy.config.depth_enabled:
        raise ValueError(f"The attention episode needs an RGB-D focal_cvae checkpoint. Got {checkpoint}.")
    env = env_config.create_envs(1, use_async_envs=False)["aloha_rgbd"][0]
    env_pre, env_post = env_config.get_env_processors()
    shares: list[float] = []
    active_shares: list[float] = []
    uniform: list[float] = []

    def record(p) -> None:
        share = p.last_modality_attention
        if share is not None:
            shares.append(float(share.depth[0]))
            active_shares.append(float(share.depth_active[0]))
            uniform.append(share.uniform_depth)

    try:
        with torch.no_grad():
            out = rollout(
                env, policy, env_pre, env_post, pre, post, seeds=[seed], predicted_latents_callback=record
            )
    finally:
        env.close()
    done = out["done"][0].numpy()
    steps = int(np.argmax(done)) + 1 if done.any() else len(done)
    rewards = out["reward"][0].numpy()[:steps]
    return {
        "scene": env_config.scene,
        "depth_share": shares[:steps],
        # Over the active (query, head) rows only, and the share of a uniform row for the token counts.
        "depth_share_active": active_shares[:steps],
        "uniform_depth_share": uniform[0] if uniform else None,
        "reward": rewards.tolist(),
        "max_reward": float(rewards.max()) if steps else 0.0,
        "seed": seed,
    }


def attention_pair(checkpoint: Path, env_config, seeds: range) -> list[dict]:
    """One successful and one failed attention episode (`attention_episode`) in `env_config`'s scene: the
    first of each among `seeds`, tried in order until both are found. Each is marked "outcome" ("success":
    the task's last phase reached, or "failure"); where every seed tried ends one way, that one alone."""
    from lerobot_focal.envs.phases import phase_names, phases_reached

    final = phase_names(env_config.task)[-1]
    found: dict[str, dict] = {}
    for seed in seeds:
        episode = attention_episode(checkpoint, env_config, seed)
        outcome = "success" if phases_reached(env_config.task, episode["max_reward"])[final] else "failure"
        found.setdefault(outcome, {**episode, "outcome": outcome, "seeds_tried": len(seeds)})
        if len(found) == 2:
            break
    return [found[o] for o in ("success", "failure") if o in found]
