r"""`lerobot-focal-report`: phase success rates of `lerobot-eval` runs in the paper's table layout.

Each `lerobot-eval` output folder holds `eval_info.json` with every episode's highest reward
(`max_rewards`). This command maps those rewards to the paper's phases (`lerobot_focal.envs.phases`)
and writes one row per policy x scene, with the success rate of each phase of both tasks, the episode
count and a 95% Wilson score interval, as Markdown (stdout or `--markdown`) and JSON (`--json`).

A run is identified by the last three folders of its path, `<policy>/<task>/<scene>`, the layout that
`examples/eval_aloha_rgbd.sh` writes. Folders given more than once for one (policy, task, scene), e.g.
runs with different seeds, are pooled; an eval_info.json reached twice counts once. A folder that holds
no `eval_info.json` itself is searched recursively. Where `eval_env.json` (written by
`lerobot-focal-bench`) records what was evaluated, the folder labels must agree with it.

    lerobot-focal-report outputs/eval_aloha_rgbd --json outputs/report.json --markdown outputs/report.md

A plain `lerobot-eval` output folder (outside that layout) needs its labels on the command line:

    lerobot-focal-report outputs/eval/2025-06-01/12-00-00_aloha_rgbd_focal_cvae \
        --task AlohaInsertion-v0 --scene normal --policy-label focal_cvae

Input mistakes print `lerobot-focal-report: error: <message>` and exit with code 2.
"""

import argparse
import json
import sys
from pathlib import Path

from lerobot_focal.bench.report.analyse.rates import phase_rows
from lerobot_focal.bench.report.collect.evals import check_labels, collect_rewards, count_phases
from lerobot_focal.bench.report.render.tables import phase_table
from lerobot_focal.constants import TASK_IDS, task_name
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.errors import UserError


def _task_id(text: str) -> str:
    """A short task name or a gym id -> the gym id (the report's labels)."""
    try:
        return TASK_IDS[task_name(text)]
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"`--task`: {error}") from None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="lerobot-focal-report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("paths", nargs="+", type=Path, help="lerobot-eval output folders (or a root of them)")
    parser.add_argument("--json", type=Path, default=None, help="write the rows as JSON here")
    parser.add_argument("--markdown", type=Path, default=None, help="write the table here instead of stdout")
    labels = parser.add_argument_group(
        "labels of eval_info.json files outside the <policy>/<task>/<scene> layout",
        "Files in the layout keep their folders' labels.",
    )
    labels.add_argument(
        "--task",
        type=_task_id,
        default=None,
        help="the task that was evaluated: " + ", ".join(f"{n} or {i}" for n, i in TASK_IDS.items()),
    )
    labels.add_argument("--scene", choices=list(SCENES), default=None, help="the scene that was evaluated")
    labels.add_argument("--policy-label", default=None, help="row label (default: the eval folder's name)")
    args = parser.parse_args(argv)
    if (args.task is None) != (args.scene is None):
        parser.error("`--task` and `--scene` go together (they label a plain lerobot-eval folder).")
    if args.policy_label is not None and args.task is None:
        parser.error("`--policy-label` needs `--task` and `--scene`.")
    try:
        check_labels(args.task, args.scene)
        rewards = collect_rewards(args.paths, task=args.task, scene=args.scene, policy=args.policy_label)
    except UserError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    rows = phase_rows(count_phases(rewards))
    table = phase_table(rows)
    if args.markdown is None:
        sys.stdout.write(table)
    else:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(table)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"confidence": 0.95, "interval": "wilson", "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
