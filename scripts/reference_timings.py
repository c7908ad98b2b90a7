"""Write src/lerobot_focal/bench/reference_timings.json: the stage times of the committed reports, which
`lerobot-focal-bench --plan` uses where a work dir has measured nothing yet (a fresh clone, a wheel).

    python scripts/reference_timings.py            # after a report in docs/benchmarks/ changed

Per report: each finished stage's seconds, units and CPU, nothing else.
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPORTS = ("cpu", "insertion_pilot", "cpu_screen")
OUT = ROOT / "src" / "lerobot_focal" / "bench" / "reference_timings.json"


def main() -> None:
    timings = {}
    for name in REPORTS:
        path = ROOT / "docs" / "benchmarks" / name / "results.json"
        status = json.loads(path.read_text())["status"]
        timings[f"docs/benchmarks/{name}/results.json"] = {
            stage: {k: entry[k] for k in ("status", "seconds", "units", "cpu") if k in entry}
            for stage, entry in sorted(status.items())
            if entry.get("status") == "done" and entry.get("seconds") and "units" in entry and "cpu" in entry
        }
    OUT.write_text(json.dumps(timings, indent=1, sort_keys=True) + "\n")
    sys.stdout.write(f"{OUT}: {sum(len(t) for t in timings.values())} stages from {len(timings)} reports\n")


if __name__ == "__main__":
    main()
