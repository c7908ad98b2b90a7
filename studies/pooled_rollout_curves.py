"""The rollout curves of several benchmark reports in one section, pooled over training seeds.

A second-seed pair trained in another work dir (e.g. one rebuilt after the first was lost) has its curve
in its own results.json; this reads the curves of every report given (`rollout_curve` and
`rollout_curve_compared`), and writes results.md's curve section for all of them together: each curve
with Fisher p against its same-seed rival, and each policy pooled over its seeds against ACT pooled
likewise (`lerobot_focal.bench.report.analyse.curves.pool_replicates`), with the plot.

Protocol v1's reports (docs/benchmarks/cpu_v1/) name a second seed as a contender of its own
(`act_seed2`, trained with `--seed=2000`); this reads those names as the run labels of today's protocol,
where the seed is part of the label (`act~seed2000`), so that the seeds pool.

    python studies/pooled_rollout_curves.py docs/benchmarks/cpu_v1/results.json \\
        docs/benchmarks/cpu_v1/seed2/results.json --preset studies/presets/cpu_v1_curves.yaml \\
        --output docs/benchmarks/cpu_v1/seeds_pooled
"""

import argparse
from pathlib import Path

from lerobot_focal.bench.presets import PRESETS, get_preset
from lerobot_focal.bench.report.analyse.curves import analyse_rollout_curves
from lerobot_focal.bench.report.collect.collected import report_curves
from lerobot_focal.bench.report.render.markdown import rollout_curve_section
from lerobot_focal.errors import UserError

# Protocol v1's second-seed contenders and the run labels they are today.
SUPERSEDED_LABELS = {"act_seed2": "act~seed2000", "focal_cvae_seed2": "focal_cvae~seed2000"}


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
    curves = {SUPERSEDED_LABELS.get(label, label): curve for label, curve in curves.items()}
    args.output.mkdir(parents=True, exist_ok=True)
    preset = get_preset(args.preset)
    md = rollout_curve_section(analyse_rollout_curves(curves, preset), preset, args.output)
    sources = ", ".join(f"`{r}`" for r in args.reports)
    text = "\n".join([f"Rollout curves of {sources}.", "", *md])
    (args.output / "rollout_curves.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
