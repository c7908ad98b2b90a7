"""The learning-speed screen's table (docs/benchmarks/cpu_screen/screen.md) from its results.json: per
row, each training seed's transfer rate at every evaluated checkpoint, their mean and spread, and the
held-out action L1 over seeds, rows against ACT (trainable norm) and against the paper's model on the
seeds both have.

    python studies/screen_table.py docs/benchmarks/cpu_screen/results.json > docs/benchmarks/cpu_screen/screen.md

The rollouts decide (seed-level mean and spread); L1 only prunes. Episodes come from results.json's
complete records (each episode's checkpoint), so a checkpoint's rate is its own, not pooled.
"""

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from lerobot_focal.bench.presets import RunId, contender_of, find_preset, seed_of
from lerobot_focal.bench.report.analyse.protocol import seed_level_test
from lerobot_focal.envs.phases import phase_names, phases_reached

TASK = "AlohaTransferCube-v0"
REFERENCE = "act_trainable_norm"
PAPER_MODEL = "focal_cvae"


def per_seed_outcomes(results: dict) -> dict[str, dict[int, dict[int, list[int]]]]:
    """contender -> checkpoint step -> seed -> 0/1 transferred outcomes of its normal-scene episodes."""
    final = phase_names(TASK)[-1]
    table: dict = defaultdict(lambda: defaultdict(dict))
    for row in results["episodes"]["checkpoints"]:
        if row["task"] != TASK or row["scene"] != "normal":
            continue
        by_step = defaultdict(list)
        for reward, step in zip(row["max_rewards"], row["checkpoints"], strict=True):
            by_step[step].append(int(phases_reached(TASK, reward)[final]))
        for step, outcomes in by_step.items():
            table[contender_of(row["run"])][step][seed_of(row["run"])] = outcomes
    return table


def paired(outcomes: dict[int, list[int]], rival: dict[int, list[int]]) -> str:
    """The seed-level difference of `outcomes` to `rival` (seed -> 0/1 outcomes) in points, over the seeds
    both have, with its paired t interval, or "-" where they share no seed."""
    common = sorted(set(outcomes) & set(rival))
    if not common:
        return "-"
    test = seed_level_test([outcomes[s] for s in common], [rival[s] for s in common])
    interval = f" [{test.low:+.1f}, {test.high:+.1f}]" if test.low is not None else f" ({test.reason})"
    return f"{test.difference:+.1f}{interval}, {len(common)} seed(s)"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("results", type=Path)
    args = parser.parse_args()
    results = json.loads(args.results.read_text())
    preset = find_preset(results["preset"], Path(__file__).resolve().parent / "presets")
    table = per_seed_outcomes(results)
    offline = results["offline"].get(TASK, {})
    steps = sorted({s for by_step in table.values() for s in by_step})
    rows = [c for c in preset.contenders if c in table]
    print(f"# The learning-speed screen: `{preset.name}`\n")
    print(
        f"Transfer cube, normal scene, {preset.eval_episodes} episodes per seed and checkpoint (environment "
        f"seeds from 100000), training seeds {list(preset.seeds)}; each seed's transferred % at each "
        "checkpoint, the mean over seeds [min, max]; the difference to ACT (trainable norm) over the seeds "
        "both have, with the paired t interval; held-out action L1 (mean over seeds). Written by "
        f"`python studies/screen_table.py {args.results}` from the report's episode records.\n"
    )
    head = "| row | seeds |" + "".join(
        f" {s}: per seed % | {s}: mean [min, max] | {s}: vs ACT, points [95% t] |" for s in steps
    )
    head += "".join(f" L1 at {s} |" for s in steps)
    print(head)
    print("|" + "---|" * (2 + 3 * len(steps) + len(steps)))
    for contender in rows:
        seeds = sorted({seed for s in steps for seed in table[contender].get(s, {})})
        cells = []
        for step in steps:
            by_seed = table[contender].get(step, {})
            rates = [100 * np.mean(by_seed[seed]) for seed in seeds if seed in by_seed]
            # One entry per seed of the row, "-" where that seed has no rollouts at this checkpoint yet.
            cells.append(
                " / ".join(
                    f"{100 * np.mean(by_seed[seed]):.0f}" if seed in by_seed else "-" for seed in seeds
                )
                or "-"
            )
            cells.append(f"{np.mean(rates):.1f} [{min(rates):.0f}, {max(rates):.0f}]" if rates else "-")
            cells.append(
                "-" if contender == REFERENCE else paired(by_seed, table.get(REFERENCE, {}).get(step, {}))
            )
        for step in steps:
            values = []
            for label, curve in offline.items():
                run = RunId.parse(label)
                if (run.contender, run.train_scene) == (contender, "normal") and step in curve["steps"]:
                    value = curve["action_l1"][curve["steps"].index(step)]
                    if value is not None:
                        values.append(value)
            cells.append(f"{np.mean(values):.4f} ({len(values)})" if values else "-")
        print(f"| {contender} | {', '.join(map(str, seeds))} | " + " | ".join(cells) + " |")
    candidates = [c for c in rows if c not in (REFERENCE, PAPER_MODEL)]
    print(
        f"\nEach row against the paper's model (`{PAPER_MODEL}`) on the seeds both have: the difference in "
        "transferred points, with the paired t interval.\n"
    )
    print("| row |" + "".join(f" {s}: vs {PAPER_MODEL}, points [95% t] |" for s in steps))
    print("|" + "---|" * (1 + len(steps)))
    for contender in candidates:
        cells = [paired(table[contender].get(s, {}), table.get(PAPER_MODEL, {}).get(s, {})) for s in steps]
        print(f"| {contender} | " + " | ".join(cells) + " |")
    provenance = results.get("provenance", {})
    fingerprints = sorted({r["demo_fingerprint"] for r in provenance.values() if r})
    commits = sorted({r["commit"] for r in provenance.values() if r})
    print(
        f"\nDemo fingerprint(s): {', '.join(fingerprints)}; commits: {', '.join(commits)}; preset hash(es): "
        f"{', '.join(sorted({r['preset_hash'] for r in provenance.values() if r}))}."
    )


if __name__ == "__main__":
    main()
