"""A tiny real recording shared by the recorder tests: 2 transfer-cube episodes at 48x64, top RGB-D."""

import dataclasses
import fcntl
import json
import os
import shutil
from pathlib import Path

import pytest

from lerobot_focal.demos.recorder import RecordingSpec
from lerobot_focal.demos.session import RecordingResult, record_dataset

TINY = {"task": "transfer_cube", "scene": "normal", "cameras": ("top",), "height": 48, "width": 64}
REPO_ID = "local/tiny_transfer_cube"


def make_spec(**overrides) -> RecordingSpec:
    return RecordingSpec(**{**TINY, **overrides})


@pytest.fixture(scope="session")
def tiny_recording(tmp_path_factory) -> RecordingResult:
    """Recorded once for the whole run, whichever pytest-xdist process asks first (under a lock in the
    processes' shared temporary folder); each process gets its own copy, so no test's recorder lock or
    write meets another process's."""
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # gw0, gw1, ...: their folders share a parent
        shared = shared.parent
    with (shared / "tiny_recording.lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        recorded = shared / "tiny_recording.json"
        if not recorded.exists():
            result = record_dataset(
                make_spec(), root=shared / "tiny_recording", num_episodes=2, repo_id=REPO_ID
            )
            recorded.write_text(json.dumps({**dataclasses.asdict(result), "root": str(result.root)}))
    fields = json.loads(recorded.read_text())
    root = tmp_path_factory.mktemp("recording") / "tiny"
    shutil.copytree(fields.pop("root"), root)
    return RecordingResult(root=root, **fields)


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime_ns) of every file under `root`: equal snapshots mean nothing was touched."""
    return {
        str(path.relative_to(root)): (path.stat().st_size, path.stat().st_mtime_ns)
        for path in sorted(root.rglob("*"))
        if path.is_file()
    }
