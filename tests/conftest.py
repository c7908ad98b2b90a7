"""Suite-wide settings: headless MuJoCo and no network, before anything imports MuJoCo or the Hub."""

import os

from lerobot_focal.video_backend import encoder_threads_at_normal_priority

# Tests record videos in this process: as root the encoder would make it real-time (see the function).
encoder_threads_at_normal_priority()

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")


def pytest_collection_modifyitems(config, items):
    """Fast tests first: a broken unit shows in seconds, before the minutes of real CLI runs (`slow`).
    The sort is stable, so each group keeps pytest's order."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)
