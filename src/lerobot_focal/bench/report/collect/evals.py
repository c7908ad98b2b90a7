"""`lerobot-eval` output folders read: every episode's highest reward and what it ran on.

Each `lerobot-eval` output folder holds `eval_info.json` with every episode's highest reward
(`max_rewards`); `collect_rewards` reads them into (policy, task, scene) -> rewards, the input of the
phase rates (`report.analyse.rates`) and of every other statistic.

A run is identified by the last three folders of its path, `<policy>/<task>/<scene>`, the layout that
`examples/eval_aloha_rgbd.sh` writes. Folders given more than once for one (policy, task, scene), e.g.
runs with different seeds, are pooled; one `eval_info.json` reached twice (a folder and its parent, or
the same folder named twice) counts once. A folder that holds no `eval_info.json` itself is searched
recursively. An `eval_info.json` outside that layout (a plain `lerobot-eval --output_dir`) is labelled by
`task` and `scene` (and `policy`, by default its folder's name) when they are given, and refused otherwise.

Where the benchmark's eval stage wrote `eval_env.json` (`{"task": <gym id>, "scene": ...}`) beside
`eval_info.json`, the labels are checked against it, so an evaluation moved under another task's or
scene's folder is an error instead of a silently relabelled row.

Input mistakes (no eval_info.json, invalid JSON, a folder outside the layout, labels contradicting
`eval_env.json`) raise `lerobot_focal.errors.UserError`, which names the file and what to do.
"""

import json
import os
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

from lerobot_focal.bench.workdir import EVAL_ENV, EVAL_INFO
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS, phase_names, phases_reached
from lerobot_focal.errors import UserError

Rewards = Mapping[tuple[str, str, str], Sequence[float]]  # (policy or run label, task, scene) -> max rewards
# (policy or run label, task, scene) -> {phase: {"successes", "episodes"}}
Counts = dict[tuple[str, str, str], dict[str, dict[str, int]]]


def find_eval_infos(paths: list[Path]) -> list[Path]:
    """`eval_info.json` files of the given run folders (or files), searching folders without one.

    Each file is listed once (by its resolved path), however many of `paths` reach it."""
    found: dict[Path, Path] = {}
    for path in paths:
        if path.is_file():
            candidates = [path]
        elif (path / EVAL_INFO).is_file():
            candidates = [path / EVAL_INFO]
        elif path.is_dir():
            candidates = sorted(path.rglob(EVAL_INFO))
        else:
            raise UserError(f"{str(path)!r} is neither an eval folder nor an {EVAL_INFO}.")
        for candidate in candidates:
            found.setdefault(candidate.resolve(), candidate)
    if not found:
        raise UserError(f"No {EVAL_INFO} under {[str(p) for p in paths]}.")
    return list(found.values())


def read_json(path: Path) -> dict:
    """The JSON object in `path`; a UserError naming the file if it is not one."""
    try:
        value = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise UserError(
            f"{str(path)!r} is not valid JSON ({error}); it may be cut short by an interrupted run. "
            "Re-run that evaluation or leave its folder out."
        ) from error
    if not isinstance(value, dict):
        raise UserError(f"{str(path)!r} must hold a JSON object. Got {type(value).__name__}.")
    return value


def episode_meta(eval_info: Path) -> list[dict]:
    """Per episode of one evaluation, in order: {"checkpoint", "env_seed"}, each None where the folder's
    `eval_env.json` does not record it (an evaluation made outside the benchmark, or before it did)."""
    episodes = len(max_rewards(eval_info))
    env_file = eval_info.parent / EVAL_ENV
    env = read_json(env_file) if env_file.is_file() else {}
    seeds = env.get("env_seeds") or [None] * episodes
    if len(seeds) != episodes:
        raise UserError(
            f"{str(env_file)!r} records {len(seeds)} environment seeds for {episodes} episodes in "
            f"{str(eval_info)!r}: the two files are of different evaluations."
        )
    return [{"checkpoint": env.get("checkpoint"), "env_seed": seed} for seed in seeds]


def collect_episode_meta(paths: list[Path]) -> dict[tuple[str, str, str], list[dict]]:
    """`episode_meta` of every episode, keyed and ordered as `collect_rewards` returns their rewards."""
    meta: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for eval_info in find_eval_infos(paths):
        meta[run_key(eval_info)].extend(episode_meta(eval_info))
    return dict(meta)


def _check_eval_env(eval_info: Path, task: str, scene: str, source: str) -> None:
    env_file = eval_info.parent / EVAL_ENV
    if not env_file.is_file():
        return
    env = read_json(env_file)
    if "task" not in env or "scene" not in env:
        raise UserError(f"{str(env_file)!r} must hold the keys 'task' and 'scene'. Got {sorted(env)}.")
    if (env["task"], env["scene"]) != (task, scene):
        raise UserError(
            f"{str(eval_info)!r} is labelled task {task!r}, scene {scene!r} ({source}), but {str(env_file)!r} "
            f"records that it evaluated task {env['task']!r}, scene {env['scene']!r}. Move the folder to "
            f"<policy>/{env['task']}/{env['scene']}/ (or correct the labels) so the row is not mislabelled."
        )


def run_key(
    eval_info: Path, *, task: str | None = None, scene: str | None = None, policy: str | None = None
) -> tuple[str, str, str]:
    """(policy, task, scene) of `.../<policy>/<task>/<scene>/eval_info.json`, checked against
    `eval_env.json` when present; a file outside that layout takes `task`, `scene` and `policy` (default:
    its folder's name) when `task` and `scene` are given."""
    parts = Path(os.path.abspath(eval_info)).parent.parts
    if len(parts) >= 3 and parts[-2] in TASKS and parts[-1] in SCENES:
        key, source = (parts[-3], parts[-2], parts[-1]), "by its folders"
    elif task is not None and scene is not None:
        key, source = (policy or parts[-1], task, scene), "by --task/--scene"
    else:
        raise UserError(
            f"{str(eval_info)!r} must lie in a folder `<policy>/<task>/<scene>/` with task one of "
            f"{list(TASKS)} and scene one of {list(SCENES)}. For a plain lerobot-eval output folder, say "
            "what it evaluated: --task TASK --scene SCENE [--policy-label NAME]."
        )
    _check_eval_env(eval_info, key[1], key[2], source)
    return key


def max_rewards(eval_info: Path) -> list[float]:
    """Every episode's highest reward of one `lerobot-eval` run."""
    per_task = read_json(eval_info).get("per_task")
    try:
        if not per_task:
            raise KeyError("per_task")
        return [float(r) for task in per_task for r in task["metrics"]["max_rewards"]]
    except (KeyError, TypeError, ValueError) as error:
        raise UserError(
            f"{str(eval_info)!r} has no `per_task` metrics with `max_rewards` ({error!r}): is it "
            f"lerobot-eval's {EVAL_INFO}?"
        ) from error


def collect_rewards(
    paths: list[Path], *, task: str | None = None, scene: str | None = None, policy: str | None = None
) -> dict[tuple[str, str, str], list[float]]:
    """(policy, task, scene) -> every episode's highest reward, over the `eval_info.json` files under
    `paths` (several folders of one key, e.g. checkpoints of one run, pool in order)."""
    rewards: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for eval_info in find_eval_infos(paths):
        key = run_key(eval_info, task=task, scene=scene, policy=policy)
        rewards[key].extend(max_rewards(eval_info))
    return dict(rewards)


def check_labels(task: str | None, scene: str | None) -> None:
    """Refuse a `task` or `scene` label (of a plain lerobot-eval folder) that is not one of ours."""
    if task is not None and task not in TASKS:
        raise UserError(f"`task` must be one of {list(TASKS)}. Got {task!r}.")
    if scene is not None and scene not in SCENES:
        raise UserError(f"`scene` must be one of {list(SCENES)}. Got {scene!r}.")


def phase_counts(task: str, episodes: Sequence[float]) -> dict[str, dict[str, int]]:
    """{phase: {"successes", "episodes"}} of `task`'s phases over the episodes' highest rewards."""
    reached = [phases_reached(task, r) for r in episodes]
    return {
        name: {"successes": sum(r[name] for r in reached), "episodes": len(episodes)}
        for name in phase_names(task)
    }


def count_phases(rewards: Rewards) -> Counts:
    """`phase_counts` of every (policy, task, scene) of `rewards` that has episodes."""
    return {key: phase_counts(key[1], episodes) for key, episodes in rewards.items() if episodes}
