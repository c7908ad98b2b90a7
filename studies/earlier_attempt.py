"""Write one earlier training attempt of a benchmark run into a report's attempts.json, from a report
committed while that attempt existed (its work dir lost since): the run's phase counts in the scene it
was trained in, and the checkpoints its finished evaluation stages name.

    python studies/earlier_attempt.py --commit 18d8eda --report docs/benchmarks/cpu \
        --run act_trainable_norm@background_color --attempt 1 \
        --status "lost with its work dir after 2 of its 3 checkpoints; trained again"

The entry is added to <report>/attempts.json (created if absent; an entry of the same run and attempt is
replaced). The report reads it on its next `lerobot-focal-bench ... --report-only`.
"""

import argparse
import json
import subprocess
from pathlib import Path

from lerobot_focal.bench.presets import find_preset, train_scene_of

REPO = Path(__file__).resolve().parents[1]


def earlier_attempt(commit: str, report: Path, run: str, attempt: int, status: str) -> dict:
    path = (report / "results.json").resolve().relative_to(REPO)
    held = json.loads(
        subprocess.run(
            ["git", "-C", str(REPO), "show", f"{commit}:{path}"], capture_output=True, text=True, check=True
        ).stdout
    )
    scene = train_scene_of(run)
    row = next(r for r in held["phase_success"] if r["policy"] == run and r["scene"] == scene)
    task, phases = next((t, p) for t, p in row["tasks"].items() if p)
    preset = find_preset(held["preset"], REPO / "studies" / "presets")
    prefix = f"eval/{run}/"
    checkpoints = sorted(
        int(name.rsplit("/", 1)[1]) if name.count("/") == 4 else preset.steps
        for name, stage in held["status"].items()
        if name.startswith(prefix) and name.split("/")[3] == scene and stage.get("status") == "done"
    )
    return {
        "run": run,
        "task": task,
        "scene": scene,
        "attempt": attempt,
        "status": status,
        "source": f"{path} at commit {commit}",
        "checkpoints": checkpoints,
        "episodes": next(iter(phases.values()))["episodes"],
        "phases": {name: rate["successes"] for name, rate in phases.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--commit", required=True)
    parser.add_argument("--report", type=Path, required=True, help="the report folder (holds results.json)")
    parser.add_argument("--run", required=True, help="the run label")
    parser.add_argument("--attempt", type=int, required=True)
    parser.add_argument("--status", required=True, help="what happened to this attempt")
    args = parser.parse_args()
    entry = earlier_attempt(args.commit, args.report, args.run, args.attempt, args.status)
    out = args.report / "attempts.json"
    entries = json.loads(out.read_text()) if out.exists() else []
    entries = [e for e in entries if (e["run"], e["attempt"]) != (entry["run"], entry["attempt"])] + [entry]
    out.write_text(json.dumps(entries, indent=2) + "\n")
    print(json.dumps(entry, indent=2))


if __name__ == "__main__":
    main()
