"""lerobot-focal-report: phase rates, Wilson intervals, the table layout and the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_focal.bench.presets import SMOKE
from lerobot_focal.bench.report.analyse.rates import phase_rows, wilson_interval
from lerobot_focal.bench.report.collect.evals import check_labels, collect_rewards, count_phases
from lerobot_focal.bench.report.render.tables import phase_table
from lerobot_focal.bench.run import runner
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.workdir import write_eval_env
from lerobot_focal.cli.report import main
from lerobot_focal.constants import TASK_IDS
from lerobot_focal.errors import UserError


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


def build_report(paths: list[Path], *, task=None, scene=None, policy=None) -> list[dict]:
    """lerobot-focal-report's rows: the eval folders collected, then their phase rates."""
    check_labels(task, scene)
    return phase_rows(count_phases(collect_rewards(paths, task=task, scene=scene, policy=policy)))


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
    table = phase_table(rows)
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
    table = phase_table(rows)
    assert "Insertion" not in table  # no row was evaluated on it: no columns
    assert table.splitlines()[0] == (
        "| policy | scene | Cube transfer: touched % | Cube transfer: lifted % | Cube transfer: transferred % "
        "| Cube transfer: n |"
    )
    write_eval_info(tmp_path / "act" / "AlohaInsertion-v0" / "normal", [4])
    rows = build_report([tmp_path])
    assert rows[1]["tasks"]["AlohaInsertion-v0"] is None  # act in shadow: no insertion episodes
    assert (
        "| act | shadow | 50.0 [9.5, 90.5] | 50.0 [9.5, 90.5] | 50.0 [9.5, 90.5] | 2 | - | - | - | - |"
        in (phase_table(rows))
    )


def test_bad_layout_and_missing_files_are_explained(tmp_path):
    write_eval_info(tmp_path / "act" / "transfer" / "dim", [1])
    with pytest.raises(UserError, match=r"<policy>/<task>/<scene>.*AlohaInsertion-v0.*--task TASK --scene"):
        build_report([tmp_path])
    with pytest.raises(UserError, match="neither an eval folder"):
        build_report([tmp_path / "nope"])
    with pytest.raises(UserError, match="No eval_info.json"):
        (tmp_path / "empty").mkdir()
        build_report([tmp_path / "empty"])


def _episodes(rows: list[dict], task: str = "AlohaTransferCube-v0") -> int:
    return next(iter(rows[0]["tasks"][task].values()))["episodes"]


def test_one_evaluation_named_twice_counts_once(tmp_path):
    run = tmp_path / "act" / "AlohaTransferCube-v0" / "dim"
    write_eval_info(run, [4, 0])
    assert _episodes(build_report([run])) == 2
    assert _episodes(build_report([run, run])) == 2  # the same folder twice
    assert _episodes(build_report([run, tmp_path])) == 2  # a folder and its parent
    assert _episodes(build_report([run / "eval_info.json", tmp_path / "act" / ".." / "act"])) == 2
    write_eval_info(tmp_path / "seed1" / "act" / "AlohaTransferCube-v0" / "dim", [4])
    assert _episodes(build_report([tmp_path, run])) == 3  # another run of the same cell still pools


def test_folder_labels_are_checked_against_eval_env(tmp_path):
    cube = tmp_path / "act" / "AlohaTransferCube-v0" / "dim"
    write_eval_info(cube, [4])
    write_eval_env(cube, "AlohaTransferCube-v0", "dim")
    assert _episodes(build_report([tmp_path])) == 1
    moved = tmp_path / "act" / "AlohaInsertion-v0" / "dim"  # a cube evaluation under an insertion folder
    write_eval_info(moved, [4])
    write_eval_env(moved, "AlohaTransferCube-v0", "dim")
    with pytest.raises(
        UserError,
        match=r"AlohaInsertion-v0/dim/eval_info.json' is labelled task 'AlohaInsertion-v0', scene 'dim' "
        r"\(by its folders\), but .*eval_env.json' records that it evaluated task 'AlohaTransferCube-v0'",
    ):
        build_report([tmp_path])
    (moved / "eval_env.json").write_text(json.dumps({"task": "AlohaInsertion-v0", "scene": "shadow"}))
    with pytest.raises(UserError, match="scene 'shadow'"):
        build_report([moved])


def test_invalid_json_names_its_file(tmp_path):
    run = tmp_path / "act" / "AlohaTransferCube-v0" / "dim"
    write_eval_info(run, [4])
    (run / "eval_info.json").write_text('{"per_task": [')
    with pytest.raises(UserError, match=r"dim/eval_info.json' is not valid JSON"):
        build_report([tmp_path])
    (run / "eval_info.json").write_text("[]")
    with pytest.raises(UserError, match=r"dim/eval_info.json' must hold a JSON object"):
        build_report([tmp_path])
    (run / "eval_info.json").write_text('{"per_task": [{"metrics": {}}]}')
    with pytest.raises(UserError, match=r"dim/eval_info.json' has no `per_task` metrics with `max_rewards`"):
        build_report([tmp_path])
    write_eval_info(run, [4])
    (run / "eval_env.json").write_text("{")
    with pytest.raises(UserError, match=r"dim/eval_env.json' is not valid JSON"):
        build_report([tmp_path])


def test_plain_lerobot_eval_folder_needs_task_and_scene(tmp_path):
    plain = tmp_path / "outputs" / "eval" / "2025-06-01" / "12-00-00_aloha_rgbd_focal_cvae"
    write_eval_info(plain, [3, 4])
    with pytest.raises(UserError, match=r"--task TASK --scene SCENE \[--policy-label NAME\]"):
        build_report([plain])
    rows = build_report([plain], task="AlohaInsertion-v0", scene="normal", policy="focal_cvae")
    assert [(r["policy"], r["scene"]) for r in rows] == [("focal_cvae", "normal")]
    assert rows[0]["tasks"]["AlohaInsertion-v0"]["contact"]["successes"] == 2
    rows = build_report([plain], task="AlohaInsertion-v0", scene="normal")
    assert rows[0]["policy"] == "12-00-00_aloha_rgbd_focal_cvae"  # default label: the folder's name
    # Layout folders keep their own labels beside a labelled plain folder.
    write_eval_info(tmp_path / "act" / "AlohaTransferCube-v0" / "dim", [4])
    rows = build_report([plain, tmp_path / "act"], task="AlohaInsertion-v0", scene="normal", policy="p")
    assert [(r["policy"], r["scene"]) for r in rows] == [("act", "dim"), ("p", "normal")]
    main([str(plain), "--task", "AlohaInsertion-v0", "--scene", "normal", "--json", str(tmp_path / "r.json")])
    assert json.loads((tmp_path / "r.json").read_text())["rows"][0]["scene"] == "normal"
    with pytest.raises(SystemExit) as exit_info:
        main([str(plain), "--task", "AlohaInsertion-v0"])
    assert exit_info.value.code == 2


def test_eval_stage_records_what_it_evaluated(tmp_path, monkeypatch):
    bench = Benchmark(SMOKE, SMOKE.runs(), tmp_path)
    stage = next(s for s in bench.plan() if s.name.startswith("eval/"))  # not a rollout-curve point

    def fake_lerobot_eval(cmd, log):
        out = Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])
        write_eval_info(out, [4])

    monkeypatch.setattr(runner, "run_logged", fake_lerobot_eval)
    _, label, task, scene = stage.name.split("/")
    run = next(r for r in bench.runs if r.label == label)
    (bench.train_dir(run) / "checkpoints" / f"{SMOKE.steps:06d}" / "pretrained_model").mkdir(parents=True)
    stage.run(tmp_path / "log")
    assert stage.done()
    eval_dir = bench.eval_dir(run, scene)
    # The folder's labels, the checkpoint's step and each episode's environment seed.
    assert json.loads((eval_dir / "eval_env.json").read_text()) == {
        "task": TASK_IDS[task],
        "scene": scene,
        "checkpoint": SMOKE.steps,
        "env_seeds": [100_000 + i for i in range(SMOKE.eval_episodes)],
    }
    assert [(r["policy"], r["scene"]) for r in build_report([eval_dir])] == [(label, scene)]


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (["lerobot-focal-report", "{tmp}/empty"], "error: No eval_info.json under"),
        (
            ["lerobot-focal-report", "{tmp}/bad"],
            "bad/act/AlohaTransferCube-v0/dim/eval_info.json' is not valid",
        ),
        pytest.param(
            ["lerobot-focal-bench", "--preset", "smoke", "--report-only", "--work-dir", "{tmp}/bad"],
            "eval/act/AlohaTransferCube-v0/dim/eval_info.json' is not valid JSON",
            marks=pytest.mark.slow,
        ),
    ],
    ids=["report-no-eval-info", "report-invalid-json", "bench-report-invalid-json"],
)
def test_user_errors_exit_2_without_a_traceback(tmp_path, command, message, capsys):
    (tmp_path / "empty").mkdir()
    bad = tmp_path / "bad" / "eval" / "act" / "AlohaTransferCube-v0" / "dim"
    write_eval_info(bad, [4])
    (bad / "eval_info.json").write_text("{")
    (tmp_path / "bad" / "act" / "AlohaTransferCube-v0" / "dim").mkdir(parents=True)
    (tmp_path / "bad" / "act" / "AlohaTransferCube-v0" / "dim" / "eval_info.json").write_text("{")
    args = [a.format(tmp=tmp_path) for a in command[1:]]
    if command[0] == "lerobot-focal-report":
        # The console script calls main(): in this process, an error other than SystemExit would escape.
        with pytest.raises(SystemExit) as exit_info:
            main(args)
        code, stderr, output = exit_info.value.code, capsys.readouterr().err, ""
    else:
        exe = Path(sys.executable).parent / command[0]
        args += ["--output", str(tmp_path / "results")]
        proc = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300, cwd=tmp_path)
        code, stderr, output = proc.returncode, proc.stderr, proc.stdout
    assert code == 2, (output + stderr)[-3000:]
    assert f"{command[0]}: error: " in stderr and message in stderr, stderr[-3000:]
    assert "Traceback" not in output + stderr


def test_main_writes_markdown_and_json(tmp_path):
    write_eval_info(tmp_path / "runs" / "focal_cvae" / "AlohaInsertion-v0" / "background_color", [3, 4])
    main([str(tmp_path / "runs"), "--json", str(tmp_path / "r.json"), "--markdown", str(tmp_path / "r.md")])
    payload = json.loads((tmp_path / "r.json").read_text())
    assert payload["interval"] == "wilson"
    assert payload["rows"][0]["tasks"]["AlohaInsertion-v0"]["contact"]["percent"] == 100.0
    assert (
        "| focal_cvae | background_color | 100.0 [34.2, 100.0] | 100.0 [34.2, 100.0] | 50.0 [9.5, 90.5] | 2 |"
        in (tmp_path / "r.md").read_text()
    )


def test_console_script_prints_the_table(tmp_path):
    write_eval_info(tmp_path / "act" / "AlohaTransferCube-v0" / "normal", [4])
    exe = Path(sys.executable).parent / "lerobot-focal-report"
    out = subprocess.run([str(exe), str(tmp_path)], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("| policy | scene | Cube transfer: touched % |")
    assert "| act | normal | 100.0 [20.7, 100.0] |" in out.stdout
