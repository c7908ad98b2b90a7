"""What a benchmark work dir holds, as both sides of the bench name it: the run side (`bench.run`) writes
it, the report side (`bench.report`) reads it. Standard library only.

Files: `status.json` (every stage's status), `measurements.json` (cost and attention),
`offline.json` and `offline_shift.json` (held-out action error), and beside each `lerobot-eval` output's
`eval_info.json` the benchmark's `eval_env.json` (what the evaluation ran on). Stage names start with
their prefix ("train", "eval", ...) and, for a run's stages, its label: "eval/<run label>/<task>/<scene>".
"""

import json
from pathlib import Path

STATUS_FILE = "status.json"
MEASUREMENTS_FILE = "measurements.json"
OFFLINE_FILE = "offline.json"
OFFLINE_SHIFT_FILE = "offline_shift.json"
EVAL_INFO = "eval_info.json"  # lerobot-eval's, with every episode's highest reward
EVAL_ENV = "eval_env.json"  # what an evaluation ran on, written beside eval_info.json by the bench

# Every held-out scoring reads every FRAME_STRIDE-th frame of a dataset (`bench.run.offline`).
FRAME_STRIDE = 5

# The stage-name prefixes that roll a run out; a report that finished all of them for a run finished it.
ROLLOUT_STAGE_PREFIXES = ("train", "eval", "curve", "eval-severity")
# Every stage-name prefix followed by the label of the run the stage belongs to.
RUN_STAGE_PREFIXES = (*ROLLOUT_STAGE_PREFIXES, "offline", "offline-shift")


def run_label_of(stage_name: str) -> str | None:
    """The run a stage belongs to ("eval/focal_cvae~seed2000/transfer_cube/dim" -> "focal_cvae~seed2000"),
    None for stages shared by runs (recordings, dataset views, measurements)."""
    prefix, _, rest = stage_name.partition("/")
    return rest.partition("/")[0] if prefix in RUN_STAGE_PREFIXES and rest else None


def write_eval_env(
    folder: Path, task: str, scene: str, *, checkpoint: int | None = None, env_seeds: list[int] | None = None
) -> None:
    """Record beside `eval_info.json` what an evaluation ran on (`task` a gym id), which the report
    checks its folder labels against, and what lerobot-eval's file does not keep: the checkpoint's training
    step and each episode's environment seed, in episode order."""
    record = {"task": task, "scene": scene, "checkpoint": checkpoint, "env_seeds": env_seeds}
    (folder / EVAL_ENV).write_text(json.dumps(record) + "\n")
