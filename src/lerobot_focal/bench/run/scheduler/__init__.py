"""The bench's generic stage scheduler and its executors; it knows nothing of LeRobot (an import-linter
contract says so): `bench.run.runner.Benchmark` plans LeRobot's commands as stages, and this runs them.

    stages (done? ready? needs) --Scheduler.execute--> executor.start(stage)
        InProcess        one at a time, in this process (the default)
        LocalProcesses   `--workers N`: forked processes, each pinned to its share of the cores
        SlurmExecutor    `--executor slurm`: one SLURM job per stage, through submitit
"""

from lerobot_focal.bench.run.scheduler.core import (
    Executor,
    Handle,
    InProcess,
    Scheduler,
    Stage,
    StageError,
    after_their_needs,
    selected,
    update_json,
    write_json,
)
from lerobot_focal.bench.run.scheduler.local import LocalProcesses
from lerobot_focal.bench.run.scheduler.slurm import SlurmExecutor, SlurmResources

__all__ = [
    "Executor",
    "Handle",
    "InProcess",
    "LocalProcesses",
    "Scheduler",
    "SlurmExecutor",
    "SlurmResources",
    "Stage",
    "StageError",
    "after_their_needs",
    "selected",
    "update_json",
    "write_json",
]
