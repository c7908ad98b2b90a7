"""`lerobot-focal-record-sim`: argument errors, and resume after a real kill of a parallel run."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_focal.cli.record_sim import main
from lerobot_focal.demos.recorder import RecordingSpec
from lerobot_focal.demos.rollout import DemoGenerator
from lerobot_focal.demos.store import RecordingStore
from tests.cli import run_cli
from tests.demos.conftest import REPO_ID

BIN = Path(sys.executable).parent

TINY_ARGS = [
    "--task",
    "transfer_cube",
    "--scene",
    "normal",
    "--cameras",
    "top",
    "--height",
    "48",
    "--width",
    "64",
]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--task", "fold_laundry"],
            "Unknown task 'fold_laundry'. Valid choices: transfer_cube (AlohaTransferCube-v0), insertion",
        ),
        (["--task", "insertion", "--scene", "foggy"], "`--scene` must be one of"),
        (["--task", "insertion", "--cameras", "moon"], "`--cameras` must be one of"),
        (["--task", "insertion", "--height", "0"], "`--height` must be a positive integer. Got '0'"),
        (["--task", "insertion", "--width", "-4"], "`--width` must be a positive integer. Got '-4'"),
        (["--task", "insertion", "--num-episodes", "0"], "`--num-episodes` must be a positive integer"),
        (["--task", "insertion", "--num-workers", "0"], "`--num-workers` must be a positive integer"),
        (["--task", "insertion", "--seed", "-1"], "`--seed` must be a non-negative integer"),
        (["--task", "insertion", "--severity", "1.5"], "`--severity` must be a number in [0, 1]"),
        (["--task", "insertion", "--repo-id", "no_slash"], "`--repo-id` must look like USER/NAME"),
        (["--task", "insertion", "--push-to-hub"], "`--push-to-hub` needs `--repo-id USER/NAME`"),
    ],
)
def test_bad_arguments_exit_with_a_clear_message(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--root", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_existing_root_with_other_features_exits_untouched(tiny_recording, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*TINY_ARGS[:-4], "--height", "60", "--width", "64", "--root", str(tiny_recording.root)])
    assert exit_info.value.code == 2
    assert "features differ from the request" in capsys.readouterr().err


@pytest.mark.slow
def test_a_second_recorder_on_a_busy_root_exits_2_without_a_traceback(tmp_path):
    root = tmp_path / "busy"
    # The spec TINY_ARGS ask for (seed 0), so only the lock stands in the way.
    spec = RecordingSpec(task="transfer_cube", scene="normal", cameras=("top",), height=48, width=64)
    with RecordingStore(root, spec).open():
        result = subprocess.run(
            [sys.executable, "-m", "lerobot_focal.cli.record_sim", *TINY_ARGS, "--root", str(root)],
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
    output = result.stdout + result.stderr
    assert result.returncode == 2, output[-3000:]
    assert f"error: Another recorder is writing to {str(root)!r}; wait for it to end." in result.stderr
    assert "Traceback" not in output


def _wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"Timed out waiting for {what}.")
        time.sleep(0.2)


@pytest.mark.slow
def test_resume_after_sigkill_mid_episode(tmp_path):
    root = tmp_path / "rec"
    shards = root / ".record_sim" / "shards"
    command = [sys.executable, "-m", "lerobot_focal.cli.record_sim", *TINY_ARGS, "--num-episodes", "3"]
    command += ["--root", str(root)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    first = subprocess.Popen(
        [*command, "--num-workers", "2"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        # Kill once an episode is committed and others are being rendered (their shards in flight).
        _wait_for(lambda: any(shards.glob("seed_*")), 240, "a committed episode")
        _wait_for(lambda: any(shards.glob(".tmp-*")), 60, "an episode in flight")
        time.sleep(1.0)
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)
    finally:
        if first.poll() is None:
            first.kill()
    committed = sorted(path.name for path in shards.glob("seed_*"))
    assert 1 <= len(committed) < 3, committed
    assert not (root / "meta").exists()  # killed before the merge: no half-written dataset at the root
    time.sleep(1.0)  # the killed run's workers die with it (PR_SET_PDEATHSIG)
    committed_files = {
        p: p.stat().st_mtime_ns for name in committed for p in (shards / name).rglob("*") if p.is_file()
    }
    assert all(p.stat().st_mtime_ns == m for p, m in committed_files.items())  # nothing rewrote them

    second = subprocess.run(
        [*command, "--num-workers", "1"], env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert second.returncode == 0, second.stderr[-3000:]
    recorded_now = int(re.search(r"\((\d+) recorded now", second.stderr).group(1))
    assert recorded_now == 3 - len(committed)

    dataset = LeRobotDataset("local/aloha_transfer_cube_normal", root=root)
    assert dataset.num_episodes == 3 and len(dataset) == 3 * 400
    generator = DemoGenerator("transfer_cube")
    actions = np.stack([row.numpy() for row in dataset.hf_dataset["action"]])
    for episode, seed in enumerate((0, 1, 2)):  # all three seeds succeed: episode k is seed k
        np.testing.assert_array_equal(
            actions[episode * 400 : (episode + 1) * 400], generator(seed).actions.astype(np.float32)
        )
    last = dataset[len(dataset) - 1]
    assert last["observation.images.top_depth"].shape == (1, 48, 64)
    assert not any(shards.iterdir())


@pytest.mark.slow
def test_push_to_hub_goes_through_lerobot_after_recording(tiny_recording):
    # No network here: with the Hub offline, LeRobotDataset.push_to_hub fails in its first Hub call,
    # which shows the finished recording reaches the real upload path (and nothing is re-recorded).
    args = [*TINY_ARGS, "--num-episodes", "2", "--root", str(tiny_recording.root)]
    args += ["--repo-id", "someone/tiny_transfer_cube", "--push-to-hub"]
    result = subprocess.run(
        [sys.executable, "-m", "lerobot_focal.cli.record_sim", *args],
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 1, result.stderr[-3000:]
    assert "(0 recorded now" in result.stderr
    assert "the dataset is complete in" in result.stderr and "OfflineModeIsEnabled" in result.stderr


@pytest.mark.slow
def test_lerobot_dataset_viz_saves_a_recording(tiny_recording, tmp_path):
    """LeRobot's own viewer (the `viz` extra: rerun-sdk) reads our RGB-D recording and writes an .rrd."""
    out = tmp_path / "rrd"
    proc = run_cli(
        [
            str(BIN / "lerobot-dataset-viz"),
            f"--repo-id={REPO_ID}",
            f"--root={tiny_recording.root}",
            "--episode-index=0",
            "--save=1",
            f"--output-dir={out}",
            "--num-workers=0",
            "--batch-size=100",
        ],
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (rrd,) = out.glob("*.rrd")
    assert rrd.stat().st_size > 10_000  # RGB, depth, state and action of every frame
