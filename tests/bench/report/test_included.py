"""A committed report continued from a new work dir: its finished runs are not run again, the protocol
over both equals the protocol of one work dir that ran everything, every episode keeps its checkpoint and
environment seed, and a report without episode records is refused, not rebuilt."""

import json
from pathlib import Path

import pytest

from lerobot_focal.bench.presets import get_preset
from lerobot_focal.bench.report.render.record import REBUILT
from lerobot_focal.bench.run.continued import continued_runs
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.workdir import run_label_of, write_eval_env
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
    """Eval folders as the bench writes them: eval_info.json and eval_env.json (checkpoint, seeds)."""
    for label in labels:
        last, before, dim, halfway = RUNS[label]
        for folder, rewards, scene, step in (
            (path / "eval" / label / TASK / "normal", last, "normal", 4000),
            (path / "eval-checkpoints" / "003500" / label / TASK / "normal", before, "normal", 3500),
            (path / "eval" / label / TASK / "dim", dim, "dim", 4000),
            (path / "eval-severity" / "0.5" / label / TASK / "dim", halfway, "dim", 4000),
        ):
            write_eval_info(folder, rewards)
            seeds = [100_000 + i for i in range(len(rewards))]
            write_eval_env(folder, TASK, scene, checkpoint=step, env_seeds=seeds)
    stages = [f"{kind}/{label}/transfer_cube" for label in labels for kind in ("train",)]
    stages += [f"eval/{label}/transfer_cube/{scene}" for label in labels for scene in ("normal", "dim")]
    (path / "status.json").write_text(json.dumps({s: {"status": "done", "seconds": 1.0} for s in stages}))
    return path


def _report(work: Path, out: Path, *extra: str) -> dict:
    from lerobot_focal.cli.bench import main

    args = ["--preset", "cpu", "--report-only", "--work-dir", str(work), "--output", str(out), *extra]
    assert main([*args, "--contenders", "focal_cvae", "act_trainable_norm"]) == 0
    return json.loads((out / "results.json").read_text())


def test_a_continued_report_gives_the_protocol_of_one_work_dir(tmp_path, capsys):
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

    # Every episode keeps its checkpoint and environment seed, through the continuation too.
    row = next(
        r for r in continued["episodes"]["checkpoints"] if (r["run"], r["scene"]) == ("focal_cvae", "normal")
    )
    assert row["checkpoints"] == [4000] * 10 + [3500] * 10
    assert row["env_seeds"] == [100_000 + i for i in range(10)] * 2
    assert continued["incomplete_records"] == {}
    assert "4 of 4 run(s) have complete records" in md

    # A report written before it held episodes is refused, not rebuilt from its phase counts.
    held = json.loads((committed / "results.json").read_text())
    del held["episodes"]
    (committed / "results.json").write_text(json.dumps(held))
    with pytest.raises(SystemExit):
        _report(new, tmp_path / "from-counts", "--include-report", str(committed))
    assert "holds no episode records" in capsys.readouterr().err


def test_records_without_checkpoints_or_seeds_are_named_not_filled_in(tmp_path):
    work = _work_dir(tmp_path / "work", ["focal_cvae", "act_trainable_norm"])
    for env in (work / "eval" / "act_trainable_norm").rglob("eval_env.json"):
        env.unlink()  # evaluated outside the bench: nothing says which checkpoint or seeds
    results = _report(work, tmp_path / "report")
    assert results["incomplete_records"] == {"act_trainable_norm": ["checkpoints", "env_seeds"]}
    row = next(r for r in results["episodes"]["budget"] if r["run"] == "act_trainable_norm")
    assert row["env_seeds"] == [None] * 10
    md = (tmp_path / "report" / "results.md").read_text()
    assert "| act_trainable_norm | each episode's checkpoint, each episode's environment seed |" in md
    # Runs an earlier version rebuilt from phase counts stay named as such when continued.
    held = json.loads((tmp_path / "report" / "results.json").read_text())
    held["episodes"]["rebuilt_runs"] = ["focal_cvae"]
    (tmp_path / "report" / "results.json").write_text(json.dumps(held))
    again = _report(tmp_path / "empty", tmp_path / "again", "--include-report", str(tmp_path / "report"))
    assert REBUILT in again["incomplete_records"]["focal_cvae"]


def test_an_earlier_attempt_is_shown_and_its_rows_computed_with_it(tmp_path, capsys):
    work = _work_dir(tmp_path / "work", list(RUNS))
    out = tmp_path / "report"
    out.mkdir()
    attempt = {
        "run": "act_trainable_norm",
        "task": TASK,
        "scene": "normal",
        "attempt": 1,
        "status": "lost after one checkpoint",
        "source": "a committed report",
        "checkpoints": [3500],
        "episodes": 10,
        "phases": {"touched": 10, "lifted": 10, "transferred": 9},
    }
    (out / "attempts.json").write_text(json.dumps([attempt]))
    results = _report(work, out)
    assert results["attempts"] == [attempt] and results["attempt_rule"] == "first complete"
    # Every episode names its run's attempt: ACT's seed 1000 is its second, the others their first.
    attempts = {(r["run"], r["attempt"]) for r in results["episodes"]["checkpoints"]}
    assert ("act_trainable_norm", 2) in attempts and ("focal_cvae", 1) in attempts
    (entry,) = results["attempt_comparisons"][TASK]
    assert entry["row"] == "Table 2, cube" and entry["attempt"]["attempt"] == 1
    # Seed 1000 of ACT at 90% (the earlier attempt) instead of 25%: the pre-registered row is unchanged.
    assert entry["rival_rate"]["per_seed_percent"] == [90.0, 25.0]
    table2 = results["protocol"][TASK]["comparisons"][0]
    assert table2["rival_rate"]["per_seed_percent"] == [25.0, 25.0]
    md = (out / "results.md").read_text()
    assert "## Every attempt" in md and "| act_trainable_norm | 1 | lost after one checkpoint |" in md
    (out / "attempts.json").write_text(json.dumps([{"run": "x"}]))
    with pytest.raises(SystemExit):
        _report(work, out)
    assert "must be a list of earlier attempts" in capsys.readouterr().err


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
