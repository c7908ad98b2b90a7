"""The video encoder's threads stay at normal priority: SVT-AV1 run as root makes them real-time."""

import os
import subprocess
import sys

import pytest

from lerobot_focal.video_backend import encoder_threads_at_normal_priority

# Encodes 20 frames with SVT-AV1 through PyAV (as LeRobot's dataset writer does) and prints the
# scheduling policies of every thread of the process, the calling one included.
ENCODE = """
import os, sys
import av
import numpy as np
from lerobot_focal.video_backend import encoder_threads_at_normal_priority
if sys.argv[1] == "drop":
    encoder_threads_at_normal_priority()
with av.open(sys.argv[2], "w") as container:
    stream = container.add_stream("libsvtav1", rate=30)
    stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
    for i in range(20):
        frame = av.VideoFrame.from_ndarray(np.full((48, 64, 3), 10 * i, dtype=np.uint8), format="rgb24")
        for packet in stream.encode(frame):
            container.mux(packet)
        if i == 10:
            policies = {os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{os.getpid()}/task")}
    for packet in stream.encode():
        container.mux(packet)
print(sorted(policies))
"""


def _cap_sys_nice_held() -> bool:
    with open(f"/proc/{os.getpid()}/status") as file:
        status = file.read()
    effective = int(next(line for line in status.splitlines() if line.startswith("CapEff:")).split()[1], 16)
    return bool(effective & (1 << 23))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux capabilities")
def test_the_encoder_runs_at_normal_priority_in_this_process_and_its_children(tmp_path):
    # conftest dropped the capability for the whole suite, so a process started from here cannot regain
    # it. Without the drop, as root, the "inherit" encoder's threads and its caller would be SCHED_FIFO.
    assert not _cap_sys_nice_held()
    for how in ("drop", "inherit"):
        video = tmp_path / f"{how}.mp4"
        done = subprocess.run(
            [sys.executable, "-c", ENCODE, how, str(video)], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert done.stdout.split("\n")[-2] == f"[{os.SCHED_OTHER}]", (how, done.stdout)
        assert video.stat().st_size > 0
    assert encoder_threads_at_normal_priority() is False  # nothing left to drop
