"""Phase success rates of `lerobot-eval` runs in the paper's table layout (the `lerobot-focal-report` logic).

Each `lerobot-eval` output folder holds `eval_info.json` with every episode's highest reward
(`max_rewards`). `build_report` maps those rewards to the paper's phases (`lerobot_focal.envs.phases`)
and returns one row per policy x scene, with the success rate of each phase of both tasks, the episode
count and a 95% Wilson score interval; `to_markdown` lays the rows out as the paper's table.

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
from dataclasses import asdict, dataclass
from pathlib import Path

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS, phase_names, phases_reached
from lerobot_focal.errors import UserError

EVAL_INFO = "eval_info.json"
EVAL_ENV = "eval_env.json"  # what an evaluation ran on, written beside eval_info.json by the bench
TASK_LABELS = {"AlohaTransferCube-v0": "Cube transfer", "AlohaInsertion-v0": "Insertion"}
Rewards = Mapping[tuple[str, str, str], Sequence[float]]  # (policy or run label, task, scene) -> max rewards


@dataclass(frozen=True)
class PhaseRate:
    """Success rate of one phase: `successes` of `episodes`, in percent, with a 95% Wilson interval."""

    successes: int
    episodes: int
    percent: float
    ci_low: float
    ci_high: float


def wilson_interval(successes: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1] (scipy's `binomtest`).

    Unlike the normal approximation it stays inside [0, 1] and is informative at 0% or 100% with the
    small episode counts of simulated evaluation (e.g. 0 of 50 -> [0, 7.1%]).
    """
    from scipy.stats import binomtest

    if episodes < 1:
        raise ValueError(f"`episodes` must be positive. Got {episodes!r}.")
    if not 0 <= successes <= episodes:
        raise ValueError(f"`successes` must be in [0, {episodes}]. Got {successes!r}.")
    interval = binomtest(successes, episodes).proportion_ci(confidence_level=confidence, method="wilson")
    return float(interval.low), float(interval.high)


def phase_rate(successes: int, episodes: int) -> PhaseRate:
    low, high = wilson_interval(successes, episodes)
    return PhaseRate(successes, episodes, 100 * successes / episodes, 100 * low, 100 * high)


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


def write_eval_env(
    folder: Path, task: str, scene: str, *, checkpoint: int | None = None, env_seeds: list[int] | None = None
) -> None:
    """Record beside `eval_info.json` what an evaluation ran on (`task` a gym id), for `run_key`, and
    what lerobot-eval's file does not keep: the checkpoint's training step and each episode's
    environment seed, in episode order."""
    record = {"task": task, "scene": scene, "checkpoint": checkpoint, "env_seeds": env_seeds}
    (folder / EVAL_ENV).write_text(json.dumps(record) + "\n")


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


def build_report(
    paths: list[Path], *, task: str | None = None, scene: str | None = None, policy: str | None = None
) -> list[dict]:
    """Rows (one per policy x scene, sorted) with each task's phase rates, or None where not evaluated.

    `task`, `scene` and `policy` label the `eval_info.json` files outside the `<policy>/<task>/<scene>`
    layout (see `run_key`)."""
    if task is not None and task not in TASKS:
        raise UserError(f"`task` must be one of {list(TASKS)}. Got {task!r}.")
    if scene is not None and scene not in SCENES:
        raise UserError(f"`scene` must be one of {list(SCENES)}. Got {scene!r}.")
    return phase_rows(collect_rewards(paths, task=task, scene=scene, policy=policy))


def phase_rows(rewards: Rewards) -> list[dict]:
    """`build_report`'s rows from rewards already read (`collect_rewards`)."""
    rows = []
    for policy, scene in sorted({(p, s) for p, _, s in rewards}, key=lambda k: (k[0], SCENES.index(k[1]))):
        row = {"policy": policy, "scene": scene, "tasks": {}}
        for task in TASKS:
            episodes = rewards.get((policy, task, scene))
            if not episodes:
                row["tasks"][task] = None
                continue
            reached = [phases_reached(task, r) for r in episodes]
            row["tasks"][task] = {
                name: asdict(phase_rate(sum(r[name] for r in reached), len(episodes)))
                for name in phase_names(task)
            }
        rows.append(row)
    return rows


def format_rate(rate: dict) -> str:
    """A PhaseRate dict as a table cell: `percent [95% CI low, high]`."""
    return f"{rate['percent']:.1f} [{rate['ci_low']:.1f}, {rate['ci_high']:.1f}]"


def to_markdown(rows: list[dict]) -> str:
    """The paper's layout: per task its three phases as `rate [95% CI]`, then the episode count. A task
    that no row was evaluated on has no columns; a row without a task some other row has shows "-"."""
    tasks = [task for task in TASKS if any(row["tasks"][task] is not None for row in rows)] or list(TASKS)
    header = ["policy", "scene"]
    for task in tasks:
        header += [f"{TASK_LABELS[task]}: {name} %" for name in phase_names(task)] + [
            f"{TASK_LABELS[task]}: n"
        ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [row["policy"], row["scene"]]
        for task in tasks:
            rates = row["tasks"][task]
            if rates is None:
                cells += ["-"] * (len(phase_names(task)) + 1)
                continue
            cells += [format_rate(rates[name]) for name in phase_names(task)]
            cells.append(str(next(iter(rates.values()))["episodes"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
