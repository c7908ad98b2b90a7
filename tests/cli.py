"""`run_cli`: a console script run for its output and effect, from the fork server where it can."""

import os
import subprocess
import tempfile
from pathlib import Path

from lerobot_focal.bench.run.forkserver import run_forked


def run_cli(cmd: list[str], *, timeout: float = 600, env: dict | None = None) -> subprocess.CompletedProcess:
    """`subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)`, but for a console
    script of this environment, from a fork of an interpreter that has imported LeRobot already
    (`lerobot_focal.bench.run.forkserver`; one per test process and environment). For the tests that need a
    command's output and effect; those about a fresh interpreter (plugin discovery, a user's shell) call
    `subprocess` themselves."""
    env = dict(os.environ if env is None else env)
    env.pop("PYTEST_CURRENT_TEST", None)  # changes with every test: one server for them all
    with tempfile.TemporaryDirectory() as folder:
        stdout, stderr = Path(folder) / "stdout", Path(folder) / "stderr"
        code = run_forked(cmd, stdout, env, stderr=stderr, timeout=timeout)
        if code is None:
            return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        out, err = (p.read_text(errors="replace") if p.exists() else "" for p in (stdout, stderr))
    return subprocess.CompletedProcess(cmd, code, out, err)
