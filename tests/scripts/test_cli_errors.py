"""The CLIs' shared conventions: wrong input prints `<prog>: error: ...` and exits 2, and every CLI takes a
task as its short name or its gym id."""

import pytest

from lerobot_focal.constants import TASK_IDS, task_name


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--contenders", "actt"], "--contenders must be among"),
        (["--scenes", "foggy"], "--scenes must be among"),
        (["--tasks", "cube"], "Valid choices: transfer_cube (AlohaTransferCube-v0)"),
        (["--seeds", "1000", "7"], "--seeds [7] are not seeds of preset 'smoke'; choose from [1000, 2000]"),
        (["--workers", "0"], "--workers must be at least 1, got 0."),
        (["--workers", "4096"], "--workers 4096 needs at least 4096 CPUs"),
        (["--executor", "slurm", "--workers", "2"], "--workers is for --executor local"),
        (["--executor", "slurm", "--slurm-time", "0"], "--slurm-time must be at least 1"),
    ],
)
def test_bench_selection_errors_are_argparse_errors(flags, message, tmp_path, capsys):
    from lerobot_focal.cli.bench import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--preset", "smoke", "--work-dir", str(tmp_path), *flags])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].startswith("lerobot-focal-bench: error: ")
    assert message in err
    assert not any(tmp_path.iterdir())  # refused before any stage


def test_a_task_is_its_short_name_or_its_gym_id():
    for name, gym_id in TASK_IDS.items():
        assert task_name(name) == name and task_name(gym_id) == name
    with pytest.raises(ValueError, match="insertion \\(AlohaInsertion-v0\\)"):
        task_name("AlohaTransferCube-v1")


def test_recorder_and_report_accept_both_task_spellings(tmp_path, capsys):
    from lerobot_focal.cli.record_sim import build_parser
    from lerobot_focal.cli.report import main as report

    args = build_parser().parse_args(["--task", "AlohaInsertion-v0", "--root", str(tmp_path)])
    assert args.task == "insertion"
    # The report labels a plain folder with the gym id, whichever spelling it was given.
    empty = tmp_path / "eval"
    empty.mkdir()
    for task in ("transfer_cube", "AlohaTransferCube-v0"):
        with pytest.raises(SystemExit) as exit_info:
            report([str(empty), "--task", task, "--scene", "normal"])
        stderr = capsys.readouterr().err
        assert exit_info.value.code == 2 and "--task" not in stderr  # refused for the empty folder only
        assert stderr.startswith("lerobot-focal-report: error: ")


def test_report_help_keeps_its_example_commands_on_their_lines(capsys):
    from lerobot_focal.cli.report import main as report

    with pytest.raises(SystemExit) as exit_info:
        report(["--help"])
    assert exit_info.value.code == 0
    assert "12-00-00_aloha_rgbd_focal_cvae \\\n" in capsys.readouterr().out


def test_bf16_training_on_a_cpu_that_emulates_bf16_is_refused_with_the_way_on(tmp_path, capsys, monkeypatch):
    from lerobot_focal import cpu_features
    from lerobot_focal.cli.bench import main

    monkeypatch.setattr(cpu_features, "native_bf16", lambda: False)
    with pytest.raises(SystemExit) as exit_info:
        main(["--preset", "cpu", "--work-dir", str(tmp_path / "work"), "--output", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "trains with bf16 autocast" in err and "Pass --fp32" in err and "20 run(s)" in err
    assert not (tmp_path / "work" / "logs").exists()  # refused before any stage


def test_the_bf16_check_passes_in_fp32_with_native_bf16_and_without_pending_trainings(tmp_path, monkeypatch):
    from dataclasses import replace

    from lerobot_focal import cpu_features
    from lerobot_focal.bench.presets import CPU
    from lerobot_focal.bench.run.runner import Benchmark, refuse_emulated_bf16
    from lerobot_focal.bench.run.scheduler import selected
    from lerobot_focal.errors import UserError

    stages = Benchmark(CPU, CPU.runs(), tmp_path).plan()
    monkeypatch.setattr(cpu_features, "native_bf16", lambda: False)
    with pytest.raises(UserError, match="train these 1 run"):
        refuse_emulated_bf16(CPU, selected(stages, ["train/act/*"]))
    refuse_emulated_bf16(replace(CPU, use_amp=False), stages)  # --fp32
    refuse_emulated_bf16(CPU, selected(stages, ["eval/*"]))  # nothing to train
    monkeypatch.setattr(cpu_features, "native_bf16", lambda: True)
    refuse_emulated_bf16(CPU, stages)
