"""A tiny real recording shared by the recorder tests: 2 transfer-cube episodes at 48x64, top RGB-D."""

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
    root = tmp_path_factory.mktemp("recording") / "tiny"
    return record_dataset(make_spec(), root=root, num_episodes=2, repo_id=REPO_ID)


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime_ns) of every file under `root`: equal snapshots mean nothing was touched."""
    return {
        str(path.relative_to(root)): (path.stat().st_size, path.stat().st_mtime_ns)
        for path in sorted(root.rglob("*"))
        if path.is_file()
    }
