"""`lerobot-focal-report`: phase success rates of `lerobot-eval` runs in the paper's table layout.

Each `lerobot-eval` output folder holds `eval_info.json` with every episode's highest reward
(`max_rewards`). This command maps those rewards to the paper's phases (`lerobot_focal.envs.phases`)
and writes one row per policy x scene, with the success rate of each phase of both tasks, the episode
count and a 95% Wilson score interval, as Markdown (stdout or `--markdown`) and JSON (`--json`).

A run is identified by the last three folders of its path, `<policy>/<task>/<scene>`, the layout that
`examples/eval_aloha_rgbd.sh` writes. Folders given more than once for one (policy, task, scene), e.g.
runs with different seeds, are pooled. A folder that holds no `eval_info.json` itself is searched
recursively.

    lerobot-focal-report outputs/eval_aloha_rgbd --json outputs/report.json --markdown outputs/report.md
"""

import argparse
import json
import sys
from pathlib import Path

from lerobot_focal.bench.report import build_report, to_markdown


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="lerobot-focal-report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("paths", nargs="+", type=Path, help="lerobot-eval output folders (or a root of them)")
    parser.add_argument("--json", type=Path, default=None, help="write the rows as JSON here")
    parser.add_argument("--markdown", type=Path, default=None, help="write the table here instead of stdout")
    args = parser.parse_args(argv)
    rows = build_report(args.paths)
    table = to_markdown(rows)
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
