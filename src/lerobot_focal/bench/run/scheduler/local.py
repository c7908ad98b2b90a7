"""The executor of `--workers N`: up to N stages at once on this machine, each in a process of its own pinned
to its share of the cores with a matching thread count (the default, one stage at a time in this process,
is `core.InProcess`)."""

import multiprocessing
import os
import sys
import traceback
from pathlib import Path

from lerobot_focal.bench.run.scheduler.core import Stage

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def core_shares(cpus: list[int], workers: int) -> list[list[int]]:
    """`workers` disjoint, equal shares of `cpus` (the remainder unused), one per worker.

    Raises:
        ValueError: fewer CPUs than workers.
    """
    if workers > len(cpus):
        raise ValueError(
            f"--workers {workers} needs at least {workers} CPUs, and this process may use {len(cpus)} "
            f"({cpus}); choose --workers 1 to {len(cpus)}."
        )
    size = len(cpus) // workers
    return [cpus[i * size : (i + 1) * size] for i in range(workers)]


class _Child:
    def __init__(self, process, error_file: Path, cores: list[int]):
        self.process = process
        self.error_file = error_file
        self.cores = cores

    def finished(self) -> bool:
        return not self.process.is_alive()

    def error(self) -> str | None:
        self.process.join()
        if self.process.exitcode == 0:
            return None
        if self.error_file.exists():
            error = self.error_file.read_text()[-2000:]
            self.error_file.unlink()
            return error
        return f"its process ended with exit code {self.process.exitcode}"


def _run_pinned(stage: Stage, log: Path, cores: list[int], error_file: Path) -> None:
    """A child's body: pin to `cores` (inherited by the commands it starts), one thread per core."""
    os.sched_setaffinity(0, cores)
    for variable in THREAD_VARIABLES:
        os.environ[variable] = str(len(cores))
    if "torch" in sys.modules:  # an in-process stage (offline scoring) computes with torch here
        sys.modules["torch"].set_num_threads(len(cores))
    try:
        stage.run(log)
    except BaseException as err:
        error_file.write_text(str(err) or traceback.format_exc())
        sys.stdout.flush()
        os._exit(1)
    os._exit(0)


class LocalProcesses:
    """Up to `workers` stages at once, each in a forked process pinned to its own `len(cpus) // workers`
    cores, with OMP/MKL thread counts (and torch's) set to match: a stage's commands (lerobot-train,
    lerobot-eval) inherit both."""

    tick_s = 0.5

    def __init__(self, workers: int, cpus: list[int] | None = None):
        self.shares = core_shares(sorted(cpus or os.sched_getaffinity(0)), workers)
        self.slots = workers
        self._children: dict[int, _Child] = {}  # share index -> its running child
        # Forked: the child has this process's imports and the stage's closures as they are.
        self._context = multiprocessing.get_context("fork")

    def start(self, stage: Stage, log: Path) -> _Child:
        free = [i for i in range(self.slots) if i not in self._children or self._children[i].finished()]
        if not free:
            raise RuntimeError(
                f"no free worker for {stage.name}: the scheduler started more than {self.slots}"
            )
        share = free[0]
        # The child's exception, beside its log: the parent reads it back when the child has ended.
        log.parent.mkdir(parents=True, exist_ok=True)
        error_file = log.with_name(f"{log.name}.error")
        error_file.unlink(missing_ok=True)
        process = self._context.Process(
            target=_run_pinned, args=(stage, log, self.shares[share], error_file), name=stage.name
        )
        process.start()
        self._children[share] = _Child(process, error_file, self.shares[share])
        return self._children[share]

    def describe(self, stage: Stage) -> str:
        return f"a local process on {len(self.shares[0])} core(s)"
