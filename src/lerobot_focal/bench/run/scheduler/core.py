"""Stages, their status file and claims, and the loop that runs them through an executor.

A stage knows whether it is done from what it left on disk, so the loop's only state is advisory: the
status file (what ran, how long, what failed) and the claims (which process runs a stage now). An
executor decides where a ready stage runs: in this process, in pinned local processes, or as SLURM jobs.
"""

import fcntl
import fnmatch
import json
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from tqdm import tqdm

from lerobot_focal.bench.workdir import STATUS_FILE
from lerobot_focal.cpu_features import cpu_description

logger = logging.getLogger(__name__)


@dataclass
class Stage:
    name: str
    kind: str  # record | view | train | eval (final checkpoint or a rollout-curve point) | measure
    done: Callable[[], bool]
    run: Callable[[Path], None]  # gets its log path
    needs: list[str] = field(default_factory=list)
    # Whether its inputs exist (e.g. checkpoints to score). A stage that is not ready stays pending
    # instead of failing, so `--only` selections can run before the stages they depend on.
    ready: Callable[[], bool] | None = None
    # Whether it may start, once ready, while a stage it needs still runs (a rollout-curve point, as soon
    # as its checkpoint is saved); otherwise it waits for them (the offline scoring of every checkpoint).
    starts_early: bool = False
    # What its time scales with, for `--plan`: a rate key ("train:focal_cvae", "eval:act", ...) and the
    # units of work (steps, episodes, checkpoints) it holds.
    rate_key: str = ""
    units: float = 1.0
    # The units it has done so far (a training's saved steps), for a stage that resumes: its status then
    # records the units of this invocation beside its seconds (else `units`), so its rate stays true.
    progress: Callable[[], float] | None = None


class StageError(RuntimeError):
    """A stage ended without producing what it should (its message names the log)."""


class Handle(Protocol):
    """A stage an executor started."""

    def finished(self) -> bool: ...

    def error(self) -> str | None:
        """Why the stage failed (its exception's message, a job's end state), None when it ran through."""


class Executor(Protocol):
    """Where ready stages run. `slots` of them run at once; `tick_s` is how often running ones are polled."""

    slots: int
    tick_s: float

    def start(self, stage: Stage, log: Path) -> Handle: ...

    def describe(self, stage: Stage) -> str:
        """The resources `stage` gets, in words, for `--plan`."""


class _Finished:
    def __init__(self, error: str | None):
        self._error = error

    def finished(self) -> bool:
        return True

    def error(self) -> str | None:
        return self._error


class InProcess:
    """Runs a stage in this process, to its end, when it is started."""

    slots = 1
    tick_s = 0.0

    def start(self, stage: Stage, log: Path) -> _Finished:
        try:
            stage.run(log)
        except Exception as err:  # a failed contender is reported, not silently dropped
            return _Finished(str(err)[-2000:])
        return _Finished(None)

    def describe(self, stage: Stage) -> str:
        return "this process"


def write_json(path: Path, payload: dict) -> None:
    """Write `payload` atomically: into a temporary file of this process and thread, then renamed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    tmp.replace(path)


def update_json(path: Path, update: Callable[[dict], None]) -> dict:
    """Read `path` (or {}), apply `update` to it in place and write it back, as one step under an exclusive
    lock: bench processes scoring at the same time each keep the others' results. Returns what was written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.with_name(f"{path.name}.lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        data = json.loads(path.read_text()) if path.exists() else {}
        update(data)
        write_json(path, data)
    return data


class Scheduler:
    """Runs stages under `work_dir` (its `status.json` and `claims/`) in order, each once, skipping the
    stages whose needs failed; knows nothing of what the stages do."""

    def __init__(self, work_dir: Path, name: str = "stages"):
        self.work = work_dir
        self.name = name
        self.status_file = work_dir / STATUS_FILE
        self.status: dict[str, dict] = (
            json.loads(self.status_file.read_text()) if self.status_file.exists() else {}
        )
        self._claims: dict[str, int] = {}  # stage -> the locked claim file's descriptor

    def log(self, name: str) -> Path:
        return self.work / "logs" / f"{name.replace('/', '_')}.log"

    def claim_file(self, name: str) -> Path:
        return self.work / "claims" / f"{name.replace('/', '_')}.pid"

    def _claim(self, name: str) -> bool:
        """Take stage `name` for this process; False when a live process holds it.

        A claim is an exclusive `flock` on the stage's claim file, held while the stage runs: the kernel
        drops it when its process ends, however it ends, so a killed benchmark's claim is free at once,
        and taking a claim is one atomic step (a file's content, e.g. a pid, can be read half-written)."""
        path = self.claim_file(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                return False
            try:
                # The holder before us may have released and removed the file between our open and our
                # lock: then we locked a file nobody else can see, and try again on the path's new one.
                same = os.path.samestat(os.fstat(fd), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())  # for a person looking; the lock decides
                self._claims[name] = fd
                return True
            os.close(fd)

    def _tell(self, name: str, line: str) -> None:
        if name not in self._told:
            self._told.add(name)
            tqdm.write(line, file=sys.stderr)

    def _release(self, name: str) -> None:
        fd = self._claims.pop(name)
        self.claim_file(name).unlink(missing_ok=True)  # removed while still locked, then unlocked
        os.close(fd)

    def _held_elsewhere(self, names: list[str]) -> bool:
        return any(_held(self.claim_file(n)) for n in names if n not in self._claims)

    def execute(
        self,
        stages: list[Stage],
        only: list[str] | None = None,
        poll_s: float = 30.0,
        executor: Executor | None = None,
    ) -> None:
        """Run every stage not yet done, in order, with a progress bar; failures are recorded, not fatal.

        `only` (globs) selects the stages to run, those matching any of them; the others in `stages` are
        still consulted, so a selected stage whose inputs are neither done nor selected stays pending
        instead of failing.

        `executor` runs each stage (default: in this process, one at a time). Up to its `slots` stages run
        at once, each claimed first; the loop starts the first stage that can start, so a stage that became
        ready meanwhile (a curve point whose checkpoint was just saved) comes before later ones.

        Several processes may execute one work dir at once (e.g. one pinned to each core): each stage is
        claimed before it runs, so each runs once, and a process whose remaining stages wait on stages
        another process is running waits `poll_s` and looks again, until nothing is left that it could
        run."""
        executor = executor or InProcess()
        by_name = {s.name: s for s in stages}
        stages = selected(stages, only)
        for s in stages:
            if s.done() and self.status.get(s.name, {}).get("status") != "done":
                self._set(s.name, **{**self.status.get(s.name, {}), "status": "done"})
        # The stage lines (`tqdm.write`) go to stderr, the bar's stream, so tqdm can clear and redraw it.
        bar = tqdm(
            total=sum(not s.done() for s in stages),
            desc=f"bench {self.name}",
            unit="stage",
            dynamic_ncols=True,
        )
        attempted: set[str] = set()  # run (or skipped) by this process in this invocation
        self._told: set[str] = set()  # stages whose wait was reported
        running: dict[str, tuple[Stage, Handle, float, float | None]] = {}
        try:
            while True:
                progressed = self._collect(running, attempted, bar)
                waiting = bool(running)
                for stage in stages:
                    if len(running) >= executor.slots:
                        break
                    if stage.name in attempted or stage.name in running or stage.done():
                        continue
                    outcome = self._try(stage, by_name, running, executor)
                    if outcome == "elsewhere":
                        waiting = True
                    elif outcome == "started":
                        progressed = True
                        if not running[stage.name][1].finished():
                            continue  # look for another stage to fill the next slot
                        self._collect(running, attempted, bar)
                        break
                    elif outcome is not None:
                        attempted.add(stage.name)
                        progressed = True
                        bar.update(1)
                        break
                if progressed:
                    continue
                if not waiting:
                    break
                time.sleep(executor.tick_s if running else poll_s)
        finally:
            for name in list(running):  # an interrupted loop: its claims go with it
                self._release(name)
            bar.close()

    def _try(self, stage: Stage, by_name: dict[str, Stage], running: dict, executor: Executor) -> str | None:
        """Start `stage` if it can start now: "started" (into `running`), "done" or "skipped";
        "elsewhere" when it or what it waits on is running (here or in another live process); None when
        it waits on stages nobody is running."""
        failed = {n for n, s in self.status.items() if s.get("status") in ("failed", "skipped")}
        blocked = [n for n in stage.needs if n in failed]
        if blocked:
            self._set(stage.name, status="skipped", reason=f"needs failed stage(s) {blocked}")
            return "skipped"
        unmet = [n for n in stage.needs if n in by_name and not by_name[n].done()]
        busy = any(n in running for n in unmet) or self._held_elsewhere(unmet)
        if busy and not stage.starts_early:
            return "elsewhere"
        if stage.ready is not None and not stage.ready():
            if busy:
                return "elsewhere"
            self._tell(stage.name, f"waiting: {stage.name} (its inputs do not exist yet; it stays pending)")
            return None
        # A stage with its own readiness test starts once ready, even with needs not done (scoring
        # selected by `--only` with checkpoints on disk); one without waits for its needs.
        if stage.ready is None and unmet:
            if busy:
                return "elsewhere"
            self._tell(stage.name, f"waiting: {stage.name} needs {unmet}, not done (it stays pending)")
            return None
        if not self._claim(stage.name):
            return "elsewhere"
        # Another process may have finished it between our look and our claim.
        if stage.done():
            self._release(stage.name)
            return "done"
        if self.status.get(stage.name, {}).get("status") in ("failed", "skipped"):
            # Tried again: its stages that wait on it are not skipped for its earlier failure meanwhile.
            self._set(stage.name, status="running")
        done_before = stage.progress() if stage.progress else None
        start = time.time()
        try:
            handle = executor.start(stage, self.log(stage.name))
        except Exception:
            self._release(stage.name)
            raise
        running[stage.name] = (stage, handle, start, done_before)
        return "started"

    def _collect(self, running: dict, attempted: set[str], bar: tqdm) -> bool:
        """Record the stages of `running` that finished; whether any did."""
        finished = [name for name, (_, handle, _, _) in running.items() if handle.finished()]
        for name in finished:
            stage, handle, start, done_before = running.pop(name)
            try:
                error = handle.error()
                log = self.log(name)
                seconds = round(time.time() - start, 1)
                if error is not None:  # a failed contender is reported, not silently dropped
                    logger.error("stage %s failed: %s", name, error)
                    self._set(name, status="failed", log=str(log), error=error[-2000:], seconds=seconds)
                else:
                    # The units its seconds cover (a resumed stage's: those of this invocation) and the
                    # CPU they were timed on, so `--plan` can read a rate from any work dir, of any
                    # preset's sizes.
                    self._set(
                        name,
                        status="done",
                        log=str(log),
                        seconds=seconds,
                        units=stage.units if done_before is None else stage.progress() - done_before,
                        cpu=cpu_description(),
                    )
                    tqdm.write(f"done: {name} in {seconds:.0f} s", file=sys.stderr)
            finally:
                self._release(name)
            attempted.add(name)
            bar.update(1)
        return bool(finished)

    def _set(self, name: str, **fields) -> None:
        """Record one stage's status; re-reads the file first, so benchmark processes running disjoint
        stage selections (`--only`) at the same time keep each other's entries."""
        self.status[name] = fields
        # One locked read-modify-write: two processes finishing stages at the same moment would otherwise
        # each write the file they read, and one entry would be lost.
        self.status = update_json(self.status_file, lambda on_disk: on_disk.__setitem__(name, fields))


def _held(claim: Path) -> bool:
    """Whether a live process holds the claim `claim` (its flock; see `Scheduler._claim`)."""
    try:
        fd = os.open(claim, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def after_their_needs(plan: list[Stage], scoring: list[Stage]) -> list[Stage]:
    """`plan` with each stage of `scoring` (offline scoring, measurements) placed right after the last
    `plan` stage it needs, in their given order; one that needs none of them goes at the end.

    The runner takes the first stage that can run, so a run's checkpoints are scored as soon as its
    training ends, before the next run trains: a work dir lost mid-campaign then costs the unfinished
    runs alone, not the held-out curves of every finished one."""
    position = {stage.name: index for index, stage in enumerate(plan)}
    after: dict[int, list[Stage]] = {}
    for stage in scoring:
        anchor = max((position[n] for n in stage.needs if n in position), default=len(plan) - 1)
        after.setdefault(anchor, []).append(stage)
    ordered = []
    for index, stage in enumerate(plan):
        ordered.append(stage)
        ordered.extend(after.pop(index, []))
    # With an empty plan every scoring stage is anchored at -1.
    return ordered + [stage for stages in after.values() for stage in stages]


def selected(stages: list[Stage], only: list[str] | None) -> list[Stage]:
    """The stages whose name matches one of the `only` globs (`--only`); all of them without."""
    if only is None:
        return stages
    return [s for s in stages if any(fnmatch.fnmatch(s.name, glob) for glob in only)]
