"""A work dir read into one `Collected` object: the finished evaluations, the three reward pools, the
rollout and held-out curves, provenance, and what an included report fills in."""

import json

from lerobot_focal.bench.presets import get_preset
from lerobot_focal.bench.report.analyse.rates import phase_rows
from lerobot_focal.bench.report.collect.collected import collect
from lerobot_focal.constants import TRANSFER_CUBE
from tests.scripts.test_report import write_eval_info

CUBE = TRANSFER_CUBE
COST = {"params_m": 15.0, "gflops": 1.5, "latency_ms": 30.0, "train_step_s": 0.5}


def _curve(l1: list[float]) -> dict:
    return {"steps": [2000, 4000], "action_l1": l1, "action_l1_depth_blanked": [None, None]}


def test_a_small_work_dir_and_an_included_report_are_collected(tmp_path):
    work = tmp_path / "work"
    write_eval_info(work / "eval" / "focal_cvae" / CUBE / "normal", [4, 4, 2, 0])  # budget checkpoint
    write_eval_info(work / "eval-checkpoints" / "003500" / "focal_cvae" / CUBE / "normal", [4, 1])
    write_eval_info(work / "eval" / "focal_cvae" / CUBE / "dim", [0, 2])
    write_eval_info(work / "eval" / "focal_cvae" / CUBE / "dim.partial", [4, 4])  # unfinished: ignored
    write_eval_info(work / "eval-severity" / "0.5" / "focal_cvae" / CUBE / "dim", [4, 1, 0])
    write_eval_info(work / "curve" / "2000" / "act_trainable_norm" / CUBE / "normal", [4, 0])
    train = work / "train" / "focal_cvae" / CUBE
    train.mkdir(parents=True)
    (train / "provenance.json").write_text(json.dumps({"commit": "abc", "demo_fingerprint": "f"}))
    own_status = {"train/focal_cvae/transfer_cube": {"status": "done", "seconds": 60.0}}
    report = {
        "path": "old/results.json",
        "preset": "cpu",
        "schema_version": 2,
        "status": {
            "train/act/transfer_cube": {"status": "done", "seconds": 30.0},
            "train/focal_cvae/transfer_cube": {"status": "done", "seconds": 50.0},
        },
        "phase_success": [],
        "offline": {CUBE: {"act": _curve([0.2, 0.1]), "focal_cvae": _curve([0.9, 0.9])}},
        "measurements": {"cost": {"act": COST, "focal_cvae": COST}},
        "episodes": {
            "checkpoints": [{"run": "act", "task": CUBE, "scene": "normal", "max_rewards": [4.0, 0.0]}],
            "budget": [{"run": "act", "task": CUBE, "scene": "normal", "max_rewards": [4.0]}],
            "severity": {"0.5": [{"run": "act", "task": CUBE, "scene": "dim", "max_rewards": [1.0]}]},
        },
    }
    # The files the run side wrote: collect reads them itself.
    (work / "status.json").write_text(json.dumps(own_status))
    (work / "measurements.json").write_text(json.dumps({"cost": {}, "attention": []}))
    offline = {"transfer_cube": {"focal_cvae": _curve([0.3, 0.15])}, "insertion": {}}
    (work / "offline.json").write_text(json.dumps(offline))
    collected = collect(
        get_preset("cpu"), work, pending=["eval/focal_cvae/transfer_cube/shadow"], included=[report]
    )

    assert collected.finished == [
        work / "eval" / "focal_cvae" / CUBE / "dim",
        work / "eval" / "focal_cvae" / CUBE / "normal",
        work / "eval-checkpoints" / "003500" / "focal_cvae" / CUBE / "normal",
    ]
    rows = {(r["policy"], r["scene"]): r["tasks"][CUBE]["transferred"] for r in phase_rows(collected.counts)}
    assert {key: (r["successes"], r["episodes"]) for key, r in rows.items()} == {
        ("act", "normal"): (1, 2),  # the included report's run, from its episodes
        ("focal_cvae", "normal"): (3, 6),  # both checkpoints pooled
        ("focal_cvae", "dim"): (0, 2),
    }
    # The pools: every checkpoint, the budget checkpoint alone, each severity; the report's run joins them.
    assert collected.rewards == {
        ("focal_cvae", CUBE, "normal"): [4.0, 4.0, 2.0, 0.0, 4.0, 1.0],
        ("focal_cvae", CUBE, "dim"): [0.0, 2.0],
        ("act", CUBE, "normal"): [4.0, 0.0],
    }
    assert collected.budget_rewards == {
        ("focal_cvae", CUBE, "normal"): [4.0, 4.0, 2.0, 0.0],
        ("focal_cvae", CUBE, "dim"): [0.0, 2.0],
        ("act", CUBE, "normal"): [4.0],
    }
    assert collected.by_severity == {
        0.5: {("focal_cvae", CUBE, "dim"): [4.0, 1.0, 0.0], ("act", CUBE, "dim"): [1.0]}
    }
    points = collected.rollout_curves["act_trainable_norm"][CUBE]
    assert [(p["step"], p["counts"]["transferred"]) for p in points] == [
        (2000, {"successes": 1, "episodes": 2})
    ]
    # Held-out curves by short task name; the work dir's own focal_cvae curve wins over the report's.
    assert collected.offline == {
        "transfer_cube": {"focal_cvae": _curve([0.3, 0.15]), "act": _curve([0.2, 0.1])}
    }
    assert collected.measurements["cost"] == {"act": {**COST, "measured_in": "old/results.json"}}
    assert collected.provenance == {"focal_cvae/transfer_cube": {"commit": "abc", "demo_fingerprint": "f"}}
    assert collected.taken_from == {"old/results.json": {"act"}}
    assert collected.from_reports == {"old/results.json": 1}  # focal_cvae's training is the work dir's
    assert collected.status["train/act/transfer_cube"]["from"] == "old/results.json"
    assert collected.pending == ["eval/focal_cvae/transfer_cube/shadow"]


def test_stages_a_report_took_from_an_earlier_one_count_for_the_report_included():
    from lerobot_focal.bench.report.collect.collected import Collected
    from lerobot_focal.bench.report.collect.included import merged_status

    # The committed report continued an older one: its stages say where they first came from.
    report = {
        "path": "/elsewhere/docs/benchmarks/cpu/results.json",
        "status": {
            "train/act/transfer_cube": {
                "status": "done",
                "from": "docs/benchmarks/cpu/results.json",
                "given_by": "docs/benchmarks/cpu/results.json",
            },
            "eval/act/transfer_cube/normal": {"status": "done"},
            "eval/act/transfer_cube/dim": {"status": "failed"},
        },
    }
    status = merged_status({"train/focal_cvae/transfer_cube": {"status": "done"}}, [report])
    collected = Collected(*[None] * 9, status=status, pending=[], included=[report], taken_from={})
    assert collected.from_reports == {report["path"]: 2}
    assert status["train/act/transfer_cube"]["from"] == "docs/benchmarks/cpu/results.json"  # its origin kept
    assert status["train/act/transfer_cube"]["given_by"] == report["path"]  # the report included here
    assert "given_by" not in status["train/focal_cvae/transfer_cube"]
