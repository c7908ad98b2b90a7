"""Phase success rates of `lerobot-eval` runs in the paper's table layout (the `lerobot-focal-report` logic).

Each `lerobot-eval` output folder holds `eval_info.json` with every episode's highest reward
(`max_rewards`). `build_report` maps those rewards to the paper's phases (`lerobot_focal.envs.phases`)
and returns one row per policy x scene, with the success rate of each phase of both tasks, the episode
count and a 95% Wilson score interval; `to_markdown` lays the rows out as the paper's table.

A run is identified by the last three folders of its path, `<policy>/<task>/<scene>`, the layout that
`examples/eval_aloha_rgbd.sh` writes. Folders given more than once for one (policy, task, scene), e.g.
runs with different seeds, are pooled. A folder that holds no `eval_info.json` itself is searched
recursively.
"""

import json
import math
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import TASKS, phase_names, phases_reached

EVAL_INFO = "eval_info.json"
Z_95 = 1.959963984540054  # standard normal quantile of 0.975
TASK_LABELS = {"AlohaTransferCube-v0": "Cube transfer", "AlohaInsertion-v0": "Insertion"}


@dataclass(frozen=True)
class PhaseRate:
    """Success rate of one phase: `successes` of `episodes`, in percent, with a 95% Wilson interval."""

    successes: int
    episodes: int
    percent: float
    ci_low: float
    ci_high: float


def wilson_interval(successes: int, episodes: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1].

    Unlike the normal approximation it stays inside [0, 1] and is informative at 0% or 100% with the
    small episode counts of simulated evaluation (e.g. 0 of 50 -> [0, 7.1%]).
    """
    if episodes < 1:
        raise ValueError(f"`episodes` must be positive. Got {episodes!r}.")
    if not 0 <= successes <= episodes:
        raise ValueError(f"`successes` must be in [0, {episodes}]. Got {successes!r}.")
    p = successes / episodes
    denom = 1 + z**2 / episodes
    centre = (p + z**2 / (2 * episodes)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / episodes + z**2 / (4 * episodes**2))
    return max(0.0, centre - half), min(1.0, centre + half)


def phase_rate(successes: int, episodes: int) -> PhaseRate:
    low, high = wilson_interval(successes, episodes)
    return PhaseRate(successes, episodes, 100 * successes / episodes, 100 * low, 100 * high)


def find_eval_infos(paths: list[Path]) -> list[Path]:
    """`eval_info.json` files of the given run folders (or files), searching folders without one."""
    found = []
    for path in paths:
        if path.is_file():
            found.append(path)
        elif (path / EVAL_INFO).is_file():
            found.append(path / EVAL_INFO)
        elif path.is_dir():
            found.extend(sorted(path.rglob(EVAL_INFO)))
        else:
            raise FileNotFoundError(f"{str(path)!r} is neither an eval folder nor an {EVAL_INFO}.")
    if not found:
        raise FileNotFoundError(f"No {EVAL_INFO} under {[str(p) for p in paths]}.")
    return found


def run_key(eval_info: Path) -> tuple[str, str, str]:
    """(policy, task, scene) from a path `.../<policy>/<task>/<scene>/eval_info.json`."""
    parts = eval_info.parent.parts
    if len(parts) < 3 or parts[-2] not in TASKS or parts[-1] not in SCENES:
        raise ValueError(
            f"{str(eval_info)!r} must lie in a folder `<policy>/<task>/<scene>/` with task one of "
            f"{list(TASKS)} and scene one of {list(SCENES)}."
        )
    return parts[-3], parts[-2], parts[-1]


def max_rewards(eval_info: Path) -> list[float]:
    """Every episode's highest reward of one `lerobot-eval` run."""
    info = json.loads(eval_info.read_text())
    per_task = info.get("per_task")
    if not per_task:
        raise ValueError(f"{str(eval_info)!r} has no `per_task` metrics: is it lerobot-eval's {EVAL_INFO}?")
    return [float(r) for task in per_task for r in task["metrics"]["max_rewards"]]


def build_report(paths: list[Path]) -> list[dict]:
    """Rows (one per policy x scene, sorted) with each task's phase rates, or None where not evaluated."""
    rewards: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for eval_info in find_eval_infos(paths):
        rewards[run_key(eval_info)].extend(max_rewards(eval_info))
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


def to_markdown(rows: list[dict]) -> str:
    """The paper's layout: per task its three phases as `rate [95% CI]`, then the episode count."""
    header = ["policy", "scene"]
    for task in TASKS:
        header += [f"{TASK_LABELS[task]}: {name} %" for name in phase_names(task)] + [
            f"{TASK_LABELS[task]}: n"
        ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [row["policy"], row["scene"]]
        for task in TASKS:
            rates = row["tasks"][task]
            if rates is None:
                cells += ["-"] * (len(phase_names(task)) + 1)
                continue
            for name in phase_names(task):
                r = rates[name]
                cells.append(f"{r['percent']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}]")
            cells.append(str(next(iter(rates.values()))["episodes"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
