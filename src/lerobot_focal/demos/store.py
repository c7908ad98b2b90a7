"""Crash-safe layout of a recording: committed one-episode shards, merged into the final dataset.

A LeRobotDataset is not safe to kill while it is written: its parquet files get their footer only in
`finalize()`, and `info.json` counts an episode before its metadata row is flushed. So every episode is
written as a dataset of its own in a temporary directory and committed with one atomic `rename`; once
all requested episodes exist, LeRobot's `aggregate_datasets` merges them (after any previously merged
dataset) into a fresh directory, which then replaces the dataset at the root through a journal that a
restart rolls forward. Whatever moment a run is killed at, the root then holds either the old or the
new dataset, every committed shard survives, and only the episode in flight is lost (and redone).

    <root>/                      the LeRobotDataset (meta/, data/, videos/) once merged
    <root>/.record_sim/
        lock                     flock of the running recorder (one recorder per root)
        spec.json                the RecordingSpec: what a resume must match
        screening.jsonl          seed -> highest reward of its scripted demo, append-only cache
        shards/seed_000012/      committed one-episode datasets not yet merged
        shards/.tmp-...          episodes in flight (removed on the next start)
        merge/                   the next dataset while it is assembled; swap.json its journal
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

from lerobot_focal.demos.recorder import RecordingSpec, build_features
from lerobot_focal.errors import UserError

logger = logging.getLogger(__name__)

STAGING_DIR = ".record_sim"
DATASET_PARTS = ("meta", "data", "videos")  # what LeRobot reads from a dataset root


def _json_features(features: dict[str, dict]) -> dict[str, dict]:
    """Features as `info.json` stores them (tuples become lists)."""
    return json.loads(json.dumps(features))


def _atomic_write_json(path: Path, payload: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    with tmp.open("rb") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, path)


class RecordingStore:
    """Directory of one recording (see the module docstring); never deletes a committed episode."""

    def __init__(self, root: Path, spec: RecordingSpec) -> None:
        self.root = Path(root)
        self.spec = spec
        self.staging = self.root / STAGING_DIR
        self.shards = self.staging / "shards"
        self.merge_dir = self.staging / "merge"
        self.journal = self.staging / "swap.json"
        self._lock_handle = None

    # -- opening -----------------------------------------------------------------------------------

    def check_compatible(self) -> None:
        """Raises `ValueError` if `root` holds anything but a recording of the same spec.

        Run before anything is written, so a bad request leaves the directory untouched.
        """
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"`--root` must be a directory. Got the file {str(self.root)!r}.")
        info_path = self.root / "meta" / "info.json"
        if info_path.exists():
            info = json.loads(info_path.read_text())
            wanted = _json_features(build_features(self.spec.cameras, self.spec.height, self.spec.width))
            have = {key: info["features"].get(key) for key in wanted}
            differing = sorted(
                key
                for key, feature in wanted.items()
                if have[key] is None
                or any(have[key].get(field) != feature.get(field) for field in ("dtype", "shape", "names"))
            )
            extra = sorted(
                set(info["features"])
                - set(wanted)
                - {"timestamp", "frame_index", "episode_index", "index", "task_index"}
            )
            if differing or extra:
                raise ValueError(
                    f"`--root` {str(self.root)!r} holds a dataset whose features differ from the request "
                    f"(differing: {differing}, not requested: {extra}). Nothing was changed; choose "
                    "another --root or repeat the original --cameras/--height/--width."
                )
        spec_path = self.staging / "spec.json"
        if spec_path.exists():
            recorded = RecordingSpec.from_json(json.loads(spec_path.read_text()))
            if recorded != self.spec:
                diff = {
                    key: (value, self.spec.as_json()[key])
                    for key, value in recorded.as_json().items()
                    if self.spec.as_json()[key] != value
                }
                raise ValueError(
                    f"`--root` {str(self.root)!r} holds a recording made with other arguments "
                    f"(recorded vs requested: {diff}). Nothing was changed; repeat the original "
                    "arguments to resume it, or choose another --root."
                )
        elif self.root.exists() and any(self.root.iterdir()):
            raise ValueError(
                f"`--root` {str(self.root)!r} exists and is not a recording of lerobot-focal-record-sim "
                f"(no {STAGING_DIR}/spec.json). Nothing was changed; choose an empty or new directory."
            )

    @contextmanager
    def open(self) -> Iterator[RecordingStore]:
        """Checks compatibility, takes the root's lock, recovers from an interrupted run."""
        self.check_compatible()
        self.shards.mkdir(parents=True, exist_ok=True)
        handle = (self.staging / "lock").open("a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as error:
            handle.close()
            raise UserError(
                f"Another recorder is writing to {str(self.root)!r}; wait for it to end."
            ) from error
        self._lock_handle = handle
        try:
            spec_path = self.staging / "spec.json"
            if not spec_path.exists():
                _atomic_write_json(spec_path, self.spec.as_json())
            self._recover()
            yield self
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
            self._lock_handle = None

    def _recover(self) -> None:
        """Finishes an interrupted swap and drops episodes that were in flight."""
        if self.journal.exists():
            logger.info("Completing the dataset swap an earlier run was killed in.")
            self._finish_swap()
        elif self.merge_dir.exists():
            shutil.rmtree(self.merge_dir)  # a merge that never reached its journal: rebuilt later
        for leftover in self.shards.glob(".tmp-*"):
            shutil.rmtree(leftover)

    # -- screening cache ---------------------------------------------------------------------------

    def load_screening(self) -> dict[int, int]:
        """seed -> highest reward of its screened demo, from earlier runs (a torn last line is ignored)."""
        path = self.staging / "screening.jsonl"
        results: dict[int, int] = {}
        if path.exists():
            for line in path.read_text().splitlines():
                try:
                    entry = json.loads(line)
                    results[int(entry["seed"])] = int(entry["max_reward"])
                except (json.JSONDecodeError, KeyError, TypeError):
                    continue
        return results

    def append_screening(self, seed: int, max_reward: int) -> None:
        with (self.staging / "screening.jsonl").open("a") as handle:
            handle.write("\n" + json.dumps({"seed": seed, "max_reward": max_reward}) + "\n")

    # -- shards ------------------------------------------------------------------------------------

    @staticmethod
    def shard_name(seed: int) -> str:
        return f"seed_{seed:09d}"

    def committed_shard(self, seed: int) -> Path | None:
        path = self.shards / self.shard_name(seed)
        return path if path.is_dir() else None

    def temporary_shard(self, seed: int) -> Path:
        """A fresh, not yet existing directory for the shard of `seed` (unique per process)."""
        return self.shards / f".tmp-{self.shard_name(seed)}-{os.getpid()}"

    def commit_shard(self, seed: int, temporary: Path) -> Path:
        """Atomically publishes a finished shard; a shard already committed for `seed` wins."""
        target = self.shards / self.shard_name(seed)
        try:
            os.rename(temporary, target)
        except OSError:
            if not target.is_dir():
                raise
            shutil.rmtree(temporary)  # the same deterministic episode was committed meanwhile
        return target

    # -- the merged dataset ------------------------------------------------------------------------

    def merged_episodes(self) -> int:
        """Number of episodes in the dataset at the root (0 before the first merge)."""
        if not (self.root / "meta" / "info.json").exists():
            return 0
        return int(json.loads((self.root / "meta" / "info.json").read_text())["total_episodes"])

    def merge(self, seeds: list[int], repo_id: str) -> None:
        """Appends the committed shards of `seeds` (in this order) to the dataset at the root.

        Args:
            seeds: seeds whose shards are committed; they become the next episodes.
            repo_id: repo id written into the merged dataset's metadata.
        """
        if not seeds:
            return
        sources = [self.root] if self.merged_episodes() else []
        sources += [self.shards / self.shard_name(seed) for seed in seeds]
        missing = [str(path) for path in sources if not (path / "meta" / "info.json").exists()]
        if missing:
            raise RuntimeError(f"Cannot merge: shards {missing} are not committed.")
        if self.merge_dir.exists():
            shutil.rmtree(self.merge_dir)
        aggregate_datasets(
            repo_ids=[repo_id] * len(sources), aggr_repo_id=repo_id, roots=sources, aggr_root=self.merge_dir
        )
        merged = LeRobotDatasetMetadata(repo_id, root=self.merge_dir)
        expected = self.merged_episodes() + len(seeds)
        if merged.total_episodes != expected:
            raise RuntimeError(f"Merged dataset has {merged.total_episodes} episodes, expected {expected}.")
        _atomic_write_json(self.journal, {"merged_seeds": seeds})
        self._finish_swap()

    def _finish_swap(self) -> None:
        """Moves the merged dataset to the root; idempotent, so a restart can roll it forward."""
        old = self.staging / "replaced"
        old.mkdir(exist_ok=True)
        for part in DATASET_PARTS:
            new_part, current, retired = self.merge_dir / part, self.root / part, old / part
            if not new_part.exists():
                continue  # already moved in by the interrupted run
            if current.exists() and not retired.exists():
                os.rename(current, retired)
            elif current.exists():
                raise RuntimeError(f"Inconsistent swap state: both {current} and {retired} exist.")
            os.rename(new_part, current)
        merged_seeds = json.loads(self.journal.read_text())["merged_seeds"]
        # The root now holds every episode: the retired dataset and the merged shards are copies. The
        # journal goes last, so a kill in between only repeats these idempotent deletions.
        shutil.rmtree(old, ignore_errors=True)
        for seed in merged_seeds:
            shutil.rmtree(self.shards / self.shard_name(seed), ignore_errors=True)
        shutil.rmtree(self.merge_dir, ignore_errors=True)
        self.journal.unlink()
