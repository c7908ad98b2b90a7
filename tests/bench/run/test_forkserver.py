"""`run_logged` through the fork server (`LEROBOT_FOCAL_FORK_SERVER=1`, which the suite sets): a console
script runs from a fork of a preloaded interpreter with what a subprocess would have had (arguments,
working directory, environment, its output in the log, its exit code or signal)."""

import signal
import sys
import textwrap
from pathlib import Path

import pytest

from lerobot_focal.bench.run import forkserver
from lerobot_focal.bench.run.runner import run_logged
from lerobot_focal.bench.run.scheduler import StageError

SCRIPT = Path(sys.executable).parent / "lerobot-focal-test-fake"


@pytest.fixture
def fake_console_script(tmp_path, monkeypatch):
    """A distribution with a console script `lerobot-focal-test-fake`, on this process's and the
    commands' path (its script file is not written: the fork server calls its entry point)."""
    site = tmp_path / "site"
    (site / "fake_cli_dist-0.0.dist-info").mkdir(parents=True)
    (site / "fake_cli_dist-0.0.dist-info" / "METADATA").write_text("Name: fake-cli-dist\nVersion: 0.0\n")
    (site / "fake_cli_dist-0.0.dist-info" / "entry_points.txt").write_text(
        f"[console_scripts]\n{SCRIPT.name} = fake_cli:main\n"
    )
    (site / "fake_cli.py").write_text(
        textwrap.dedent(
            """
            import os, sys
            def main():
                print("argv", sys.argv[1:], "cwd", os.getcwd())
                print("env", os.environ["WANDB_MODE"], os.environ["FAKE_VAR"], os.environ["MUJOCO_GL"])
                print("preloaded", "lerobot.scripts.lerobot_train" in sys.modules, "mujoco" in sys.modules)
                print("path", sys.path[0], flush=True)
                sys.stderr.write("to stderr\\n")
                mode = sys.argv[1]
                if mode == "raise":
                    raise ValueError("boom")
                if mode == "kill":
                    os.kill(os.getpid(), 9)
                return {"ok": 0, "exit": 3}[mode]
            """
        )
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", f"{site}:{Path(forkserver.__file__).parents[3]}")
    monkeypatch.setenv(forkserver.ENV_FLAG, "1")
    monkeypatch.setenv("FAKE_VAR", "from the caller")
    monkeypatch.setenv("WANDB_MODE", "online")  # run_logged disables it for its commands
    monkeypatch.chdir(tmp_path)
    return site


@pytest.mark.slow
def test_a_forked_command_gets_its_arguments_cwd_environment_log_and_exit_code(
    fake_console_script, tmp_path, monkeypatch
):
    log = tmp_path / "logs" / "fake.log"
    run_logged([str(SCRIPT), "ok", "--flag=1"], log)
    text = log.read_text()
    assert f"$ {SCRIPT} ok --flag=1\n" in text
    assert f"argv ['ok', '--flag=1'] cwd {tmp_path}\n" in text
    assert "env disabled from the caller egl\n" in text  # the variables run_logged sets, in the child
    assert "preloaded True False\n" in text  # LeRobot imported by the server, MuJoCo not
    assert f"path {SCRIPT.parent}\n" in text and "to stderr\n" in text

    monkeypatch.chdir(fake_console_script)
    with pytest.raises(StageError, match="exit code 3"):
        run_logged([str(SCRIPT), "exit"], log)
    assert f"cwd {fake_console_script}\n" in log.read_text()
    with pytest.raises(StageError, match="exit code 1") as raised:
        run_logged([str(SCRIPT), "raise"], log)
    assert "Traceback" in str(raised.value) and "ValueError: boom" in str(raised.value)
    with pytest.raises(StageError, match=f"exit code {-signal.SIGKILL}"):
        run_logged([str(SCRIPT), "kill"], log)
    # All of them from one server, started for this environment.
    assert len([s for s in forkserver._servers.values() if s.proc.poll() is None]) >= 1


def test_without_the_flag_or_for_another_program_commands_run_as_subprocesses(tmp_path, monkeypatch):
    monkeypatch.delenv(forkserver.ENV_FLAG, raising=False)
    assert forkserver.run_forked([str(SCRIPT), "ok"], tmp_path / "log", {}) is None
    monkeypatch.setenv(forkserver.ENV_FLAG, "1")
    assert forkserver.run_forked(["/bin/true"], tmp_path / "log", {}) is None
    log = tmp_path / "log"
    run_logged(["/bin/sh", "-c", "echo $WANDB_MODE"], log)
    assert log.read_text().endswith("disabled\n")
