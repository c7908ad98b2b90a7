"""The video decoder LeRobot uses for the datasets we create and open: PyAV, named explicitly.

Without a backend, LeRobot (`get_safe_default_video_backend`) tries torchcodec; where torchcodec is
installed but cannot load (its FFmpeg or torch build does not match), every call logs the whole loading
traceback before it falls back to PyAV. Our datasets, and the `lerobot-train` runs the benchmark starts
(`--dataset.video_backend`), name PyAV instead, and say so once per process. No heavy imports.

It also keeps the encoder's threads at normal priority (`encoder_threads_at_normal_priority`).
"""

import contextlib
import ctypes
import functools
import logging
import os
import sys
import warnings
from collections.abc import Iterator

VIDEO_BACKEND = "pyav"
# The logger of LeRobot's `get_safe_default_video_backend`.
_PROBE_LOGGER = "lerobot.utils.import_utils"

logger = logging.getLogger(__name__)

# Read when `datasets` is imported and when the SVT-AV1 encoder loads: our CLIs set them first.
QUIET_WRITING_ENV = {
    # SVT-AV1, LeRobot's video encoder, logs its whole configuration for every video it starts; 1 keeps
    # its errors.
    "SVT_LOG": "1",
    # `datasets` draws a "Map" bar per episode written, which would break our tqdm bars.
    "HF_DATASETS_DISABLE_PROGRESS_BARS": "1",
}


# Linux capability numbers and prctl/capget codes (linux/capability.h, linux/prctl.h).
_CAP_SYS_NICE = 23
_PR_CAPBSET_DROP = 24
_CAPABILITY_VERSION_3 = 0x20080522


class _CapHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]


class _CapData(ctypes.Structure):
    _fields_ = [
        ("effective", ctypes.c_uint32),
        ("permitted", ctypes.c_uint32),
        ("inheritable", ctypes.c_uint32),
    ]


def encoder_threads_at_normal_priority() -> bool:
    """Drop CAP_SYS_NICE from this process and everything it starts; True if it was held.

    SVT-AV1, LeRobot's video encoder, makes its threads and the calling thread real-time (SCHED_FIFO,
    priority 99) when it may, i.e. when run as root. A real-time thread that busy-waits keeps every
    normal thread off its core for good; pinned to one core (one process per core), a recorder or a test
    process then stalls, and SIGKILL cannot end it while it spins. Without the capability the encoder
    runs at normal priority and writes the same videos. Linux only; elsewhere, and without the
    capability, nothing changes. Call before the first video is encoded, from the main thread (threads
    started afterwards inherit it).
    """
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    header, data = _CapHeader(_CAPABILITY_VERSION_3, 0), (_CapData * 2)()
    if libc.capget(ctypes.byref(header), data) != 0 or not data[0].permitted & (1 << _CAP_SYS_NICE):
        return False
    libc.prctl(_PR_CAPBSET_DROP, _CAP_SYS_NICE, 0, 0, 0)  # children started by exec lose it too
    keep = ~(1 << _CAP_SYS_NICE) & 0xFFFFFFFF
    data[0].effective &= keep
    data[0].permitted &= keep
    data[0].inheritable &= keep
    if libc.capset(ctypes.byref(header), data) != 0:
        logger.warning("lerobot-focal: could not drop CAP_SYS_NICE (errno %d).", ctypes.get_errno())
        return False
    return True


def quiet_dataset_writing() -> None:
    """Silence the encoder's and `datasets`' per-video chatter in this process and those it starts, and
    keep the encoder's threads at normal priority (`encoder_threads_at_normal_priority`).

    A variable the user set keeps its value. Call before `datasets` or PyAV is imported.
    """
    encoder_threads_at_normal_priority()
    for name, value in QUIET_WRITING_ENV.items():
        os.environ.setdefault(name, value)
    # `datasets` reads its variable once, at import, into `datasets.config` and `datasets.utils.tqdm`;
    # the plugin's LeRobot imports (ACT's config imports LeRobot's policy factory) load it before any CLI
    # runs, so give the loaded modules the value the variable would have given them.
    config = sys.modules.get("datasets.config")
    value = os.environ.get("HF_DATASETS_DISABLE_PROGRESS_BARS", "").upper()
    if config is not None and value in config.ENV_VARS_TRUE_VALUES:
        for name in ("datasets.config", "datasets.utils.tqdm"):
            if (module := sys.modules.get(name)) is not None:
                module.HF_DATASETS_DISABLE_PROGRESS_BARS = True
        if (tqdm_module := sys.modules.get("datasets.utils.tqdm")) is not None:
            tqdm_module.disable_progress_bars()
    # LeRobot's `SuppressProgressBars` re-enables the bars on exit, which `datasets` refuses with a warning
    # while the variable is set: the refusal is what we asked for.
    warnings.filterwarnings("ignore", message="Cannot enable progress bars", category=UserWarning)


@functools.cache
def video_backend() -> str:
    """LeRobot's `video_backend` for our datasets; the first call logs the choice (one line)."""
    logger.info(
        "lerobot-focal: datasets decode their videos with %s (LeRobot's torchcodec is not tried).",
        VIDEO_BACKEND,
    )
    return VIDEO_BACKEND


def video_backend_flag() -> str:
    """The `lerobot-train` flag that names the same backend (and logs the choice like `video_backend`)."""
    return f"--dataset.video_backend={video_backend()}"


class _DropTorchcodecProbe(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "torchcodec" not in record.getMessage()


@contextlib.contextmanager
def quiet_backend_probe() -> Iterator[None]:
    """Within: LeRobot's torchcodec probe logs nothing.

    For LeRobot tools that open a dataset without a backend argument (`dataset_tools.remove_feature`
    returns one) when we do not decode through that object; the rest of LeRobot's logging is untouched.
    """
    probe_logger = logging.getLogger(_PROBE_LOGGER)
    quiet = _DropTorchcodecProbe()
    probe_logger.addFilter(quiet)
    try:
        yield
    finally:
        probe_logger.removeFilter(quiet)
