"""Suite-wide settings (headless MuJoCo, no network, before anything imports MuJoCo or the Hub) and shared fixtures."""

import os

import pytest

from lerobot_focal.video_backend import encoder_threads_at_normal_priority

# Tests record videos in this process: as root the encoder would make it real-time (see the function).
encoder_threads_at_normal_priority()

# Under pytest-xdist (`-n`), one test process per core: each, and the CLIs it starts, computes on its
# share of the cores instead of every process using all of them.
if workers := int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0")):
    share = max(1, len(os.sched_getaffinity(0)) // workers)
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, str(share))

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")
# The bench's stage CLIs (lerobot-train, lerobot-eval, the recorder) start from a fork of an interpreter
# that has imported LeRobot once, not a fresh one each (`lerobot_focal.bench.run.forkserver`); the tests that
# start a CLI as a user does, and one bench run (tests/scripts/test_bench_smoke.py), leave it out.
os.environ.setdefault("LEROBOT_FOCAL_FORK_SERVER", "1")


# Modules with a heavy test that go after the slow modules, not with the two benchmark modules: under
# pytest-xdist each process starts with two modules, so a third heavy one would queue behind the SLURM
# module's minutes instead of going to the process that finishes the smoke module first.
AFTER_THE_SLOW = ("test_gpu_window.py",)


def pytest_collection_modifyitems(config, items):
    """In one process, fast tests first: a broken unit shows in seconds, before the minutes of real CLI
    runs (`slow`), and the benchmark runs (`heavy`) last. Under pytest-xdist, the other way round: the
    heavy modules start at once, one per process, and the other tests fill the processes meanwhile
    (scripts/test.sh keeps this order: --no-loadscope-reorder). The sort is stable, so each group keeps
    pytest's order."""

    def rank(item) -> float:
        if item.path.name in AFTER_THE_SLOW:
            return 0.5
        return 2 if item.get_closest_marker("heavy") else 1 if item.get_closest_marker("slow") else 0

    items.sort(key=(lambda item: -rank(item)) if workers > 0 else rank)


@pytest.fixture
def demos_without_files(monkeypatch):
    """For training stages run with `run_logged` replaced and no recorded demos, whose fingerprint a
    provenance record needs (tests/bench/test_provenance.py tests it): the record names the demos only."""
    from lerobot_focal.bench.run import runner

    monkeypatch.setattr(
        runner, "run_provenance", lambda preset, dataset, recording=None: {"demos": str(dataset)}
    )
