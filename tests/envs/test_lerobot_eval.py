"""`lerobot-eval` on `--env.type=aloha_rgbd` with a randomly initialised focal_cvae (RGB + depth inputs)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli import run_cli
from tests.policy.tiny import TINY_POLICY_FLAGS

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_lerobot_eval_batched_async_on_the_shadow_scene(tmp_path):
    # The <policy>/<task>/<scene> layout that lerobot-focal-report reads.
    out_dir = tmp_path / "focal_cvae" / "AlohaInsertion-v0" / "shadow"
    cmd = [
        str(BIN / "lerobot-eval"),
        f"--config_path={REPO / 'configs' / 'env' / 'insertion_120x160_shadow.yaml'}",
        "--env.observation_height=48",
        "--env.observation_width=64",
        "--env.episode_length=10",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--eval.use_async_envs=true",
        f"--output_dir={out_dir}",
        *TINY_POLICY_FLAGS,
        "--policy.use_depth=true",  # fail loudly if the env's depth does not reach the policy
    ]
    # A fresh shell on a headless machine: no GL backend chosen, the env module must choose EGL itself.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads((out_dir / "eval_info.json").read_text())
    metrics = info["per_task"][0]["metrics"]
    assert info["overall"]["n_episodes"] == 2
    assert len(metrics["max_rewards"]) == 2 and all(0 <= r <= 4 for r in metrics["max_rewards"])
    assert len(list((out_dir / "videos").rglob("*.mp4"))) == 2
    assert "'scene': 'shadow'" in proc.stdout + proc.stderr  # the preset's scene, as lerobot-eval logs it

    report = run_cli([str(BIN / "lerobot-focal-report"), str(tmp_path)])
    assert report.returncode == 0, report.stderr[-3000:]
    row = next(line for line in report.stdout.splitlines() if line.startswith("| focal_cvae | shadow |"))
    assert row.rstrip(" |").endswith("| 2")  # the insertion episode count
