"""lerobot-focal-report: phase rates, Wilson intervals, the table layout and the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_focal.bench.report import build_report, to_markdown, wilson_interval
from lerobot_focal.scripts.report import main


def write_eval_info(folder: Path, max_rewards: list[float]) -> None:
    """An `eval_info.json` shaped like lerobot-eval's (per_task / metrics / max_rewards)."""
    folder.mkdir(parents=True, exist_ok=True)
    metrics = {
        "sum_rewards": max_rewards,
        "max_rewards": max_rewards,
        "successes": [r == 4 for r in max_rewards],
        "video_paths": [],
    }
    info = {"per_task": [{"task_group": "aloha_rgbd", "task_id": 0, "metrics": metrics}], "overall": {}}
    (folder / "eval_info.json").write_text(json.dumps(info))


def test_wilson_interval_known_values():
    assert wilson_interval(0, 50) == pytest.approx((0.0, 0.0713), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="`successes` must be in"):
        wilson_interval(11, 10)


def test_phases_per_task_and_pooling(tmp_path):
    # Transfer cube: touched >= 1, lifted >= 2, transferred = 4 (reward 3 is no phase of the paper).
    write_eval_info(tmp_path / "act" / "AlohaTransferCube-v0" / "dim", [0, 1, 2, 3])
    write_eval_info(tmp_path / "again" / "act" / "AlohaTransferCube-v0" / "dim", [4, 4, 0, 0])
    # Insertion: grasped >= 2, contact >= 3, inserted = 4.
    write_eval_info(tmp_path / "act" / "AlohaInsertion-v0" / "dim", [1, 2, 3, 4])
    paths = [
        tmp_path / "act" / "AlohaTransferCube-v0" / "dim",
        tmp_path / "again",
        tmp_path / "act" / "AlohaInsertion-v0",
    ]
    rows = build_report(paths)
    assert [(r["policy"], r["scene"]) for r in rows] == [("act", "dim")]
    cube = rows[0]["tasks"]["AlohaTransferCube-v0"]
    assert {k: (v["successes"], v["episodes"]) for k, v in cube.items()} == {
        "touched": (5, 8),
        "lifted": (4, 8),
        "transferred": (2, 8),
    }
    insertion = rows[0]["tasks"]["AlohaInsertion-v0"]
    assert {k: v["successes"] for k, v in insertion.items()} == {"grasped": 3, "contact": 2, "inserted": 1}
    table = to_markdown(rows)
    assert "| act | dim | 62.5 [30.6, 86.3] |" in table
    assert table.count("\n") == 3


def test_rows_ordered_by_policy_then_scene_and_missing_task(tmp_path):
    for policy in ("focal", "act"):
        for scene in ("shadow", "normal"):
            write_eval_info(tmp_path / policy / "AlohaTransferCube-v0" / scene, [4, 0])
    rows = build_report([tmp_path])
    assert [(r["policy"], r["scene"]) for r in rows] == [
        ("act", "normal"),
        ("act", "shadow"),
        ("focal", "normal"),
        ("focal", "shadow"),
    ]
    assert rows[0]["tasks"]["AlohaInsertion-v0"] is None
    assert "| - | - | - | - |" in to_markdown(rows)


def test_bad_layout_and_missing_files_are_explained(tmp_path):
    write_eval_info(tmp_path / "act" / "transfer" / "dim", [1])
    with pytest.raises(ValueError, match=r"<policy>/<task>/<scene>.*AlohaInsertion-v0"):
        build_report([tmp_path])
    with pytest.raises(FileNotFoundError, match="neither an eval folder"):
        build_report([tmp_path / "nope"])
    with pytest.raises(FileNotFoundError, match="No eval_info.json"):
        (tmp_path / "empty").mkdir()
        build_report([tmp_path / "empty"])


def test_main_writes_markdown_and_json(tmp_path):
    write_eval_info(tmp_path / "runs" / "focal_cvae" / "AlohaInsertion-v0" / "background_color", [3, 4])
    main([str(tmp_path / "runs"), "--json", str(tmp_path / "r.json"), "--markdown", str(tmp_path / "r.md")])
    payload = json.loads((tmp_path / "r.json").read_text())
    assert payload["interval"] == "wilson"
    assert payload["rows"][0]["tasks"]["AlohaInsertion-v0"]["contact"]["percent"] == 100.0
    assert (
        "| focal_cvae | background_color | - | - | - | - | 100.0 [34.2, 100.0] |"
        in (tmp_path / "r.md").read_text()
    )


def test_console_script_prints_the_table(tmp_path):
    write_eval_info(tmp_path / "act" / "AlohaTransferCube-v0" / "normal", [4])
    exe = Path(sys.executable).parent / "lerobot-focal-report"
    out = subprocess.run([str(exe), str(tmp_path)], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("| policy | scene | Cube transfer: touched % |")
    assert "| act | normal | 100.0 [20.7, 100.0] |" in out.stdout
