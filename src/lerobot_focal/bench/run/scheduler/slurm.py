"""An executor that runs each stage as a SLURM job, through submitit.

The stage itself (a picklable callable: it builds and runs its LeRobot command, or scores in-process) is
the job's function, so a job does exactly what a local stage does, on a node, in the shared work dir. A
job is requeued by submitit when SLURM signals a pre-emption or its time limit (the stage resumes from
what it left on disk: `lerobot-train --resume`); a job that ends otherwise (`scancel`, a node failure)
leaves its stage failed, and the next invocation of the bench resumes it the same way. A job still queued
or running when its bench process ends is adopted, not submitted again, by the next invocation.
"""

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

from lerobot_focal.bench.run.scheduler.core import Stage, write_json

# squeue's states of a job that has not ended (a requeued job passes through several of them).
ACTIVE_STATES = frozenset(
    {
        "PENDING",
        "CONFIGURING",
        "RUNNING",
        "COMPLETING",
        "REQUEUED",
        "REQUEUE_HOLD",
        "REQUEUE_FED",
        "RESIZING",
        "SUSPENDED",
        "PREEMPTED",
        "SIGNALING",
        "STAGE_OUT",
    }
)


# States of a job SLURM ended before its function did.
INTERRUPTED_STATES = frozenset(
    {"CANCELLED", "PREEMPTED", "NODE_FAIL", "TIMEOUT", "DEADLINE", "BOOT_FAIL", "OUT_OF_MEMORY"}
)

# How many times a job may reach its time limit and be requeued: a 100k-step training in 4-hour jobs.
MAX_TIME_LIMITS = 50


def job_state(job_id: str) -> str | None:
    """SLURM's state of job `job_id` (squeue also lists ended jobs for `MinJobAge`, 300 s by default);
    None when squeue no longer knows it. squeue, not sacct: sacct needs accounting storage, which a
    cluster may not keep."""
    out = subprocess.run(
        ["squeue", "--noheader", "--states=all", f"--jobs={job_id}", "--format=%T"],
        capture_output=True,
        text=True,
        check=False,
    )
    states = out.stdout.split() if out.returncode == 0 else []
    return states[0] if states else None


class StageJob:
    """The function of a stage's job: runs the stage; on pre-emption or timeout submitit calls
    `checkpoint` and requeues the same stage, which resumes from its files."""

    def __init__(self, stage: Stage, log: Path):
        self.stage = stage
        self.log = log

    def __call__(self) -> None:
        self.stage.run(self.log)

    def checkpoint(self):
        import submitit

        return submitit.helpers.DelayedSubmission(StageJob(self.stage, self.log))


class _Job:
    def __init__(self, job):
        self.job = job

    @property
    def job_id(self) -> str:
        return str(self.job.job_id)

    def finished(self) -> bool:
        # By SLURM's state, not by the result file alone: a cancelled job may write its stage's error
        # before SLURM has marked it CANCELLED, and `error` tells a cancelled job by that state.
        return job_state(self.job_id) not in ACTIVE_STATES

    def error(self) -> str | None:
        state = job_state(self.job_id)
        if self.job.paths.result_pickle.exists():
            exception = self.job.exception()
            if exception is None:
                return None
            # A job SLURM ended (scancel, a node failure) may still write its stage's error: its command
            # was killed.
            if state not in INTERRUPTED_STATES:
                return f"SLURM job {self.job_id} failed: {str(exception)[-1800:]}"
            why = f"its command was stopped ({str(exception)[-300:]})"
        else:
            why = f"job log: {self.job.paths.stderr}"
        return (
            f"SLURM job {self.job_id} ended {state or 'and left the queue'} before its stage finished "
            f"({why}); run the bench again to resume the stage from what it saved"
        )


@dataclass
class SlurmResources:
    """What each job asks for (`--slurm-*`); GPUs go to the stages that compute on the preset's device."""

    partition: str | None = None
    gpus_per_job: int = 0
    cpus_per_job: int = 1
    time_min: int = 240
    setup: tuple[str, ...] = ()
    gpu_kinds: tuple[str, ...] = ("train", "eval", "measure")

    def for_stage(self, stage: Stage) -> dict:
        """submitit's parameters for `stage`'s job."""
        gpus = self.gpus_per_job if stage.kind in self.gpu_kinds else 0
        params = {
            "name": stage.name,
            "timeout_min": self.time_min,
            "cpus_per_task": self.cpus_per_job,
            "slurm_setup": [
                # One thread per CPU of the job: SLURM does not say so to torch, whose default is every
                # core of the node.
                f"export OMP_NUM_THREADS={self.cpus_per_job} MKL_NUM_THREADS={self.cpus_per_job}",
                *self.setup,
            ],
        }
        if self.partition:
            params["slurm_partition"] = self.partition
        if gpus:
            params["gpus_per_node"] = gpus
        return params

    def describe(self, stage: Stage) -> str:
        p = self.for_stage(stage)
        gpus = p.get("gpus_per_node", 0)
        where = f"partition {self.partition}" if self.partition else "the default partition"
        return f"a SLURM job on {where}: {self.cpus_per_job} CPU(s), {gpus} GPU(s), {self.time_min} min"


class SlurmExecutor:
    """Up to `max_jobs` stages at once, each one job; job logs and submission files under `folder`."""

    tick_s = 5.0

    def __init__(self, folder: Path, resources: SlurmResources, max_jobs: int = 8):
        self.folder = folder
        self.resources = resources
        self.slots = max_jobs

    def _job_file(self, stage: Stage) -> Path:
        return self.folder / "jobs" / f"{stage.name.replace('/', '_')}.json"

    def start(self, stage: Stage, log: Path) -> _Job:
        import submitit

        job_file = self._job_file(stage)
        if job_file.exists():  # submitted by an earlier invocation: adopted while it runs
            job_id = json.loads(job_file.read_text())["job_id"]
            if job_state(job_id) in ACTIVE_STATES:
                return _Job(submitit.SlurmJob(folder=self.folder / "%j", job_id=job_id))
        # A training longer than --slurm-time goes on in the same job, requeued at each time limit.
        executor = submitit.AutoExecutor(
            folder=self.folder / "%j", cluster="slurm", slurm_max_num_timeout=MAX_TIME_LIMITS
        )
        executor.update_parameters(**self.resources.for_stage(stage))
        job = executor.submit(StageJob(stage, log))
        write_json(job_file, {"job_id": str(job.job_id), "stage": stage.name})
        return _Job(job)

    def describe(self, stage: Stage) -> str:
        return self.resources.describe(stage)

    def job_id(self, stage: Stage) -> str | None:
        """The id of `stage`'s latest job, None when it was never submitted."""
        job_file = self._job_file(stage)
        return json.loads(job_file.read_text())["job_id"] if job_file.exists() else None
