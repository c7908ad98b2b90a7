"""A committed report continued from a new work dir: its finished runs are not run again, and the protocol
over both equals the protocol of one work dir that ran everything, also for a report that holds only
phase counts."""

import json
from pathlib import Path

from lerobot_focal.bench.included import (
    RECONSTRUCTED,
    continued_runs,
    episodes_from_phase_counts,
    run_label_of,
)
from lerobot_focal.bench.presets import get_preset
from lerobot_focal.bench.runner import Benchmark
from tests.scripts.test_report import write_eval_info

TASK = "AlohaTransferCube-v0"
# Per run: (budget checkpoint, the checkpoint before it) in normal, the budget in dim, dim at severity 0.5.
RUNS = {
    "focal_cvae": ([4] * 9 + [2], [4] * 8 + [1, 0], [0] * 7 + [2, 4, 4], [4] * 5 + [0] * 5),
    "act_trainable_norm": ([4] * 3 + [2] * 7, [4] * 2 + [0] * 8, [0] * 10, [1] * 10),
    "focal_cvae~seed2000": ([4] * 7 + [2] * 3, [4] * 9 + [0], [3, 2, 1, 0, 4, 4, 0, 0, 0, 0], [4] * 10),
    "act_trainable_norm~seed2000": ([4] * 1 + [1] * 9, [4] * 4 + [0] * 6, [2] * 10, [0] * 10),
}


def _work_dir(path: Path, labels: list[str]) -> Path:
    for label in labels:
        last, before, dim, halfway = RUNS[label]
        write_eval_info(path / "eval" / label / TASK / "normal", last)
        write_eval_info(path / "eval-checkpoints" / "003500" / label / TASK / "normal", before)
        write_eval_info(path / "eval" / label / TASK / "dim", dim)
        write_eval_info(path / "eval-severity" / "0.5" / label / TASK / "dim", halfway)
    stages = [f"{kind}/{label}/transfer_cube" for label in labels for kind in ("train",)]
    stages += [f"eval/{label}/transfer_cube/{scene}" for label in labels for scene in ("normal", "dim")]
    (path / "status.json").write_text(json.dumps({s: {"status": "done", "seconds": 1.0} for s in stages}))
    return path


def _report(work: Path, out: Path, *extra: str) -> dict:
    from lerobot_focal.cli.bench import main

    args = ["--preset", "cpu", "--report-only", "--work-dir", str(work), "--output", str(out), *extra]
    assert main([*args, "--contenders", "focal_cvae", "act_trainable_norm"]) == 0
    return json.loads((out / "results.json").read_text())


def test_a_continued_report_gives_the_protocol_of_one_work_dir(tmp_path):
    whole = _report(_work_dir(tmp_path / "whole", list(RUNS)), tmp_path / "whole-report")
    seed1000 = ["focal_cvae", "act_trainable_norm"]
    committed = tmp_path / "committed"
    first = _report(_work_dir(tmp_path / "lost", seed1000), committed)
    assert {e["run"] for e in first["episodes"]["checkpoints"]} == set(seed1000)
    assert sorted(first["episodes"]["severity"]) == ["0.5"]
    new = _work_dir(tmp_path / "new", ["focal_cvae~seed2000", "act_trainable_norm~seed2000"])
    continued = _report(new, tmp_path / "continued", "--include-report", str(committed))
    assert continued["protocol"] == whole["protocol"]
    assert continued["protocol"][TASK]["comparisons"][0]["seeds"] == [1000, 2000]
    # The continued report holds every episode again, so a later work dir can continue it in turn.
    assert sorted(map(json.dumps, continued["episodes"]["checkpoints"])) == sorted(
        map(json.dumps, whole["episodes"]["checkpoints"])
    )
    md = (tmp_path / "continued" / "results.md").read_text()
    assert (
        f"- run(s) taken whole from `{committed / 'results.json'}`: `act_trainable_norm`, `focal_cvae`" in md
    )

    # A report written before it held episodes gives the same protocol from its phase counts.
    held = json.loads((committed / "results.json").read_text())
    rebuilt = episodes_from_phase_counts(held)
    assert rebuilt["source"] == RECONSTRUCTED
    for pool in ("checkpoints", "budget"):
        assert {(e["run"], e["scene"]) for e in rebuilt[pool]} == {
            (e["run"], e["scene"]) for e in held["episodes"][pool]
        }
    del held["episodes"]
    (committed / "results.json").write_text(json.dumps(held))
    from_counts = _report(new, tmp_path / "from-counts", "--include-report", str(committed))
    assert from_counts["protocol"] == whole["protocol"]
    assert RECONSTRUCTED in (tmp_path / "from-counts" / "results.md").read_text()
    assert from_counts["episodes"]["reconstructed_runs"] == sorted(seed1000)
    # Continued once more, the rebuilt runs are still said to be rebuilt; runs of real episodes are not.
    again = _report(new, tmp_path / "again", "--include-report", str(tmp_path / "from-counts"))
    assert again["protocol"] == whole["protocol"]
    assert again["episodes"]["reconstructed_runs"] == sorted(seed1000)
    assert RECONSTRUCTED in (tmp_path / "again" / "results.md").read_text()
    assert "reconstructed_runs" not in continued["episodes"]


def test_rebuilt_episodes_reach_the_same_phases():
    # 10 episodes: 8 touched, 5 lifted, 2 transferred -> highest rewards 0 x2, 1 x3, 2 x3, 4 x2.
    phases = {"touched": (8, 10), "lifted": (5, 10), "transferred": (2, 10)}
    report = {
        "phase_success": [
            {
                "policy": "act~seed2000",
                "scene": "dim",
                "tasks": {
                    TASK: {name: {"successes": s, "episodes": n} for name, (s, n) in phases.items()},
                    "AlohaInsertion-v0": None,
                },
            }
        ]
    }
    rebuilt = episodes_from_phase_counts(report)
    entry = rebuilt["checkpoints"][0]
    assert (entry["run"], entry["scene"]) == ("act~seed2000", "dim")
    assert sorted(entry["max_rewards"]) == [0.0] * 2 + [1.0] * 3 + [2.0] * 3 + [4.0] * 2
    assert rebuilt["budget"] == [entry]  # a secondary cell: only the budget checkpoint was evaluated


def test_only_runs_a_report_finished_and_the_work_dir_never_started_are_continued(tmp_path):
    preset = get_preset("cpu")
    runs = preset.runs(contenders=("focal_cvae", "act_trainable_norm"))
    bench = Benchmark(preset, runs, tmp_path / "work")
    names = [s.name for s in bench.plan()]
    rollout = [n for n in names if run_label_of(n) and n.split("/")[0] != "offline"]
    focal = [n for n in rollout if run_label_of(n) == "focal_cvae"]
    act = [n for n in rollout if run_label_of(n) == "act_trainable_norm"]
    assert any(n.startswith("eval-severity/") for n in focal) and any("/3500" in n for n in focal)
    report = {"status": {n: {"status": "done"} for n in focal + act[:-1]}, "path": "r.json"}
    assert continued_runs(bench, [report]) == {"focal_cvae"}  # act_trainable_norm has a stage left
    bench.status = {focal[0]: {"status": "failed"}}  # the work dir started focal_cvae itself
    assert continued_runs(bench, [report]) == set()
    assert run_label_of("record/transfer_cube/normal") is None
    assert run_label_of("eval-severity/focal_cvae~seed2000/transfer_cube/dim/0.5") == "focal_cvae~seed2000"
