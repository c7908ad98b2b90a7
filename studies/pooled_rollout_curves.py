"""The rollout curves of several benchmark reports in one section, pooled over training seeds.

A second-seed pair trained in another work dir (e.g. one rebuilt after the first was lost) has its curve
in its own results.json; this reads the curves of every report given (`rollout_curve` and
`rollout_curve_compared`), and writes results.md's curve section for all of them together: each curve
with Fisher p against its same-seed rival, and each policy pooled over its seeds against ACT pooled
likewise (`lerobot_focal.bench.report.analyse.curves.pool_replicates`), with the plot.

    python studies/pooled_rollout_curves.py docs/benchmarks/cpu/results.json \\
        <work dir>/report-seed2/results.json --preset cpu --output docs/benchmarks/cpu/seeds
"""

import argparse
from pathlib import Path

from lerobot_focal.bench.presets import PRESETS, get_preset
from lerobot_focal.bench.report.analyse.curves import analyse_rollout_curves
from lerobot_focal.bench.report.collect.collected import report_curves
from lerobot_focal.bench.report.render.markdown import rollout_curve_section
from lerobot_focal.errors import UserError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reports", type=Path, nargs="+", help="results.json files of benchmark runs")
    parser.add_argument("--preset", required=True, help=f"the reports' preset ({list(PRESETS)} or a file)")
    parser.add_argument(
        "--output", type=Path, required=True, help="folder for rollout_curves.md and the plot"
    )
    args = parser.parse_args()
    try:
        curves = report_curves(args.reports)
    except UserError as err:
        parser.error(str(err))
    args.output.mkdir(parents=True, exist_ok=True)
    preset = get_preset(args.preset)
    md = rollout_curve_section(analyse_rollout_curves(curves, preset), preset, args.output)
    sources = ", ".join(f"`{r}`" for r in args.reports)
    text = "\n".join([f"Rollout curves of {sources}.", "", *md])
    (args.output / "rollout_curves.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
