"""One recording run: screen seeds, record the missing episodes (optionally in parallel), merge.

The episodes of a recording are fixed by its `RecordingSpec` alone: episode k is the k-th seed, counting
from `spec.seed` upwards, whose scripted demo reaches reward 4 in the joint-space screening. Screening
results are cached, shards are committed one by one (`store.RecordingStore`), so a killed run started
again with the same arguments redoes only the episodes that were in flight, and `--num-workers` changes
the speed, never the result.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from lerobot_focal.constants import SUCCESS_REWARD
from lerobot_focal.demos.recorder import EpisodeRecorder, RecordingSpec, write_intrinsics
from lerobot_focal.demos.rollout import DemoGenerator
from lerobot_focal.demos.store import RecordingStore

logger = logging.getLogger(__name__)

# Give up when this many seeds per requested episode fail in a row: the scripted policy is broken.
MAX_SEEDS_PER_EPISODE = 20
_PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)


@dataclass(frozen=True)
class Progress:
    """What a progress callback learns after every screened batch and every committed episode.

    `phase` is "screening" while seeds are screened (`episodes_done` is not known yet: 0) and
    "recording" from then on.
    """

    phase: str
    episodes_done: int
    episodes_total: int
    seeds_screened: int
    seeds_succeeded: int


@dataclass(frozen=True)
class RecordingResult:
    root: Path
    num_episodes: int
    episodes_recorded_now: int
    seeds_screened: int
    seeds_succeeded: int
    seconds: float

    @property
    def scripted_success_rate(self) -> float:
        return self.seeds_succeeded / max(self.seeds_screened, 1)


class _Worker:
    """Screens and records episodes in one process (the main one, or a pool worker)."""

    def __init__(self, spec: RecordingSpec, root: Path, repo_id: str) -> None:
        self.spec, self.root, self.repo_id = spec, Path(root), repo_id
        self._generator: DemoGenerator | None = None
        self._recorder: EpisodeRecorder | None = None

    def screen(self, seed: int) -> tuple[int, int]:
        if self._generator is None:
            self._generator = DemoGenerator(self.spec.task)
        return seed, self._generator(seed, self.spec.episode_length).max_reward

    def record(self, seed: int) -> int:
        """Renders `seed`'s episode into a temporary shard and commits it; returns `seed`."""
        if self._recorder is None:
            self._recorder = EpisodeRecorder(self.spec)
        store = RecordingStore(self.root, self.spec)
        temporary = store.temporary_shard(seed)
        self._recorder.record(seed, temporary, self.repo_id)
        store.commit_shard(seed, temporary)
        return seed


# State of a pool worker process (one `_Worker` per process, built by the pool's initializer).
_POOL_WORKER: list[_Worker] = []


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this worker when the recorder dies, so a killed run leaves no orphans."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _init_pool_worker(spec: RecordingSpec, root: Path, repo_id: str) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _POOL_WORKER.append(_Worker(spec, root, repo_id))


def _pool_screen(seed: int) -> tuple[int, int]:
    return _POOL_WORKER[0].screen(seed)


def _pool_record(seed: int) -> int:
    return _POOL_WORKER[0].record(seed)


def _plan(
    spec: RecordingSpec,
    num_episodes: int,
    store: RecordingStore,
    screen_many: Callable[[list[int]], list[tuple[int, int]]],
    batch_size: int,
    report: Callable[[int, int], None],
) -> tuple[list[int], int, int]:
    """The first `num_episodes` successful seeds from `spec.seed` on, screening what is not cached.

    Returns:
        (seeds, number of seeds screened so far, number of those that succeeded).
    """
    cache = store.load_screening()
    seeds: list[int] = []
    next_seed, screened, succeeded = spec.seed, 0, 0
    limit = spec.seed + MAX_SEEDS_PER_EPISODE * num_episodes
    while len(seeds) < num_episodes:
        if next_seed >= limit:
            raise RuntimeError(
                f"Only {len(seeds)} of {num_episodes} scripted demos succeeded in {screened} seeds; "
                "the scripted policy is not working for this task."
            )
        batch = list(range(next_seed, min(next_seed + batch_size, limit)))
        missing = [seed for seed in batch if seed not in cache]
        for seed, max_reward in screen_many(missing):
            cache[seed] = max_reward
            store.append_screening(seed, max_reward)
        for seed in batch:
            if len(seeds) == num_episodes:
                break
            screened += 1
            if cache[seed] >= SUCCESS_REWARD:
                succeeded += 1
                seeds.append(seed)
        next_seed = batch[-1] + 1
        report(screened, succeeded)
    return seeds, screened, succeeded


def record_dataset(
    spec: RecordingSpec,
    *,
    root: Path,
    num_episodes: int,
    repo_id: str,
    num_workers: int = 1,
    on_progress: Callable[[Progress], None] | None = None,
) -> RecordingResult:
    """Records (or resumes, or extends) the dataset of `spec` at `root` up to `num_episodes` episodes.

    Args:
        spec: what to record.
        root: dataset root (created if missing; must hold nothing else).
        num_episodes: episodes the dataset must have at the end.
        repo_id: repo id in the dataset's metadata.
        num_workers: processes recording episodes in parallel (1 = in this process).
        on_progress: called after each screened batch and each committed episode.

    Returns:
        Counts and timing of the run.
    """
    if not isinstance(num_episodes, int) or num_episodes < 1:
        raise ValueError(f"`num_episodes` must be a positive integer. Got {num_episodes!r}.")
    if not isinstance(num_workers, int) or num_workers < 1:
        raise ValueError(f"`num_workers` must be a positive integer. Got {num_workers!r}.")
    start = time.monotonic()
    notify = on_progress or (lambda progress: None)
    store = RecordingStore(root, spec)
    with store.open():
        merged = store.merged_episodes()
        pool = None
        if num_workers > 1:
            pool = ProcessPoolExecutor(
                max_workers=num_workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_pool_worker,
                initargs=(spec, Path(root), repo_id),
            )
        local = _Worker(spec, Path(root), repo_id)
        try:
            screen_many = (
                (lambda seeds: list(pool.map(_pool_screen, seeds)))
                if pool is not None
                else (lambda seeds: [local.screen(seed) for seed in seeds])
            )
            counts = {"done": 0}
            phase = ["screening"]

            def report(screened: int, succeeded: int) -> None:
                notify(Progress(phase[0], counts["done"], target, screened, succeeded))

            target = max(num_episodes, merged)
            seeds, screened, succeeded = _plan(spec, target, store, screen_many, 4 * num_workers, report)
            pending = [seed for seed in seeds[merged:] if store.committed_shard(seed) is None]
            counts["done"] = target - len(pending)
            phase[0] = "recording"
            report(screened, succeeded)
            if pool is not None:
                futures: list[Future] = [pool.submit(_pool_record, seed) for seed in pending]
                for future in as_completed(futures):
                    future.result()
                    counts["done"] += 1
                    report(screened, succeeded)
            else:
                for seed in pending:
                    local.record(seed)
                    counts["done"] += 1
                    report(screened, succeeded)
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        store.merge(seeds[merged:], repo_id)
        write_intrinsics(spec, Path(root))
        return RecordingResult(
            root=Path(root),
            num_episodes=store.merged_episodes(),
            episodes_recorded_now=len(pending),
            seeds_screened=screened,
            seeds_succeeded=succeeded,
            seconds=time.monotonic() - start,
        )
