"""The video decoder LeRobot uses for the datasets we create and open: PyAV, named explicitly.

Without a backend, LeRobot (`get_safe_default_video_backend`) tries torchcodec; where torchcodec is
installed but cannot load (its FFmpeg or torch build does not match), every call logs the whole loading
traceback before it falls back to PyAV. Our datasets, and the `lerobot-train` runs the benchmark starts
(`--dataset.video_backend`), name PyAV instead, and say so once per process. No heavy imports.
"""

import contextlib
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


def quiet_dataset_writing() -> None:
    """Silence the encoder's and `datasets`' per-video chatter in this process and those it starts.

    A variable the user set keeps its value. Call before `datasets` or PyAV is imported.
    """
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
