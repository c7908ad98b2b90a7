"""The bench on a real one-node SLURM cluster (scripts/slurm_localhost.sh) through its SLURM executor:
stages as jobs, a failure reported, a pre-empted job requeued and resumed, a cancelled training resumed
by the next invocation, and the smoke preset's tables equal to those of a local run.

The cluster needs root and Debian's slurm-wlm and munge; without them these tests are skipped, except
where LEROBOT_FOCAL_REQUIRE_SLURM=1 (CI, whose `.ci/run` installs them), where they fail."""

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from lerobot_focal.bench.run.forkserver import ENV_FLAG as FORK_SERVER_FLAG
from lerobot_focal.bench.run.scheduler import Scheduler, SlurmExecutor, SlurmResources, Stage
from lerobot_focal.bench.run.scheduler.slurm import ACTIVE_STATES, job_state
from tests.scripts.test_bench_smoke import smoke_cmd

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.heavy


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """A one-node cluster for this module; SLURM_CONF points at it while the module runs."""
    missing = [exe for exe in ("munged", "slurmctld", "slurmd", "sbatch") if shutil.which(exe) is None]
    reason = None
    if os.geteuid() != 0:
        reason = "the one-node SLURM cluster needs root"
    elif missing:
        reason = f"no {missing}: apt-get install -y slurm-wlm munge"
    if reason:
        if os.environ.get("LEROBOT_FOCAL_REQUIRE_SLURM") == "1":
            pytest.fail(reason)
        pytest.skip(reason)
    folder = tmp_path_factory.mktemp("slurm")
    script = ROOT / "scripts" / "slurm_localhost.sh"
    up = subprocess.run(["bash", str(script), "up", str(folder)], capture_output=True, text=True)
    assert up.returncode == 0, up.stdout + up.stderr
    previous = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = str(folder / "slurm.conf")
    yield folder
    subprocess.run(["bash", str(script), "down", str(folder)], check=False)
    if previous is None:
        os.environ.pop("SLURM_CONF")
    else:
        os.environ["SLURM_CONF"] = previous


def _node_of_job() -> str:
    return os.environ.get("SLURMD_NODENAME", "")


def _counting_stage(folder: Path, name: str, until: int, needs=(), fail: bool = False) -> Stage:
    """A stage that counts to `until` in `folder/<name>.count`, one step per 0.3 s, resuming from the
    count on disk (as a training resumes from its last checkpoint), and logs each start with its job."""
    counter = folder / f"{name.replace('/', '_')}.count"

    def count() -> int:
        return int(counter.read_text()) if counter.exists() else 0

    def run(log: Path) -> None:
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("a") as out:
            out.write(f"start at {count()} in job {os.environ.get('SLURM_JOB_ID')} on {_node_of_job()}\n")
        if fail:
            raise RuntimeError(f"{name} broke on purpose")
        while count() < until:
            time.sleep(0.3)
            counter.write_text(str(count() + 1))

    return Stage(name, "train", lambda: count() >= until, run, list(needs), progress=count)


def test_stages_run_as_jobs_in_order_and_a_failure_is_reported(slurm, tmp_path):
    stages = [
        _counting_stage(tmp_path, "train/a", 3),
        _counting_stage(tmp_path, "eval/a", 1, needs=["train/a"]),
        _counting_stage(tmp_path, "train/broken", 1, fail=True),
        _counting_stage(tmp_path, "eval/broken", 1, needs=["train/broken"]),
    ]
    scheduler = Scheduler(tmp_path / "work")
    executor = SlurmExecutor(tmp_path / "work" / "slurm", SlurmResources(cpus_per_job=1), max_jobs=2)
    scheduler.execute(stages, poll_s=0.5, executor=executor)
    status = json.loads((tmp_path / "work" / "status.json").read_text())
    assert {n: s["status"] for n, s in status.items()} == {
        "train/a": "done",
        "eval/a": "done",
        "train/broken": "failed",
        "eval/broken": "skipped",
    }
    assert "broke on purpose" in status["train/broken"]["error"]
    assert "SLURM job" in status["train/broken"]["error"]
    # Each ran in a job of its own, after what it needs.
    jobs = {s.name: executor.job_id(s) for s in stages}
    assert jobs["train/a"] != jobs["eval/a"] and jobs["eval/broken"] is None
    assert "in job " + jobs["eval/a"] in scheduler.log("eval/a").read_text()
    assert status["train/a"]["units"] == 3  # its progress, counted as a local stage's
    assert not list((tmp_path / "work" / "claims").iterdir())


def test_a_preempted_job_is_requeued_and_resumes_where_it_stopped(slurm, tmp_path):
    stage = _counting_stage(tmp_path, "train/long", 25)
    scheduler = Scheduler(tmp_path / "work")
    executor = SlurmExecutor(tmp_path / "work" / "slurm", SlurmResources(cpus_per_job=1), max_jobs=1)
    handle = executor.start(stage, scheduler.log(stage.name))
    deadline = time.time() + 120
    while (
        not (tmp_path / "train_long.count").exists() or int((tmp_path / "train_long.count").read_text()) < 3
    ):
        assert time.time() < deadline and not handle.finished(), scheduler.log(stage.name).read_text()
        time.sleep(0.2)
    # SLURM's pre-emption warning (the signal submitit's jobs are sent before a pre-emption or their
    # time limit): the job checkpoints and requeues itself.
    handle.job._interrupt()
    while not handle.finished():
        assert time.time() < deadline + 120, job_state(handle.job_id)
        time.sleep(0.5)
    assert handle.error() is None and stage.done()
    starts = [line for line in scheduler.log(stage.name).read_text().splitlines() if line.startswith("start")]
    assert len(starts) == 2, starts  # started again once, by the requeue, in the same job
    assert starts[0].startswith("start at 0") and not starts[1].startswith("start at 0")
    assert {line.split(" in job ")[1].split()[0] for line in starts} == {handle.job_id}


def test_a_job_still_running_is_adopted_by_the_next_invocation(slurm, tmp_path):
    stage = _counting_stage(tmp_path, "train/adopted", 10)
    work = tmp_path / "work"
    first = SlurmExecutor(work / "slurm", SlurmResources(cpus_per_job=1), max_jobs=1)
    handle = first.start(stage, work / "logs" / "train_adopted.log")
    deadline = time.time() + 60
    while job_state(handle.job_id) != "RUNNING":
        assert time.time() < deadline, job_state(handle.job_id)
        time.sleep(0.2)
    # The bench process that submitted it is gone; the next one takes its job over.
    Scheduler(work).execute([stage], poll_s=0.5, executor=SlurmExecutor(work / "slurm", SlurmResources()))
    assert stage.done()
    starts = (work / "logs" / "train_adopted.log").read_text().splitlines()
    assert len(starts) == 1 and job_state(handle.job_id) not in ACTIVE_STATES


# The smoke preset's focal_cvae, first seed, in the normal scene: every stage kind (record, view, train,
# rollout-curve and checkpoint evaluations, offline scoring, measurements, the report) with one run, and
# stages that go out as jobs side by side (the recordings, the views, the evaluations). The local smoke
# test runs the whole preset: both rivals, both seeds and the seed-level comparison.
SELECTION = ("--contenders", "focal_cvae", "--scenes", "normal", "--seeds", "1000")


def _bench(work: Path, out: Path, *flags: str) -> list[str]:
    return [*smoke_cmd(work, out), *SELECTION, *flags]


def _tables(report: Path) -> dict:
    """The parts of a report that say what the runs did (not how long they took, nor where)."""
    results = json.loads((report / "results.json").read_text())
    kept = ("phase_success", "protocol", "comparisons", "rollout_curve", "offline", "episodes")
    return {key: results[key] for key in kept}


def test_smoke_through_slurm_resumes_a_cancelled_training_and_matches_a_local_run(slurm, tmp_path):
    # Through SLURM as a user runs it: the stage CLIs true subprocesses inside the jobs, not forked from a
    # server, so the local reference below also checks that the fork server gives what they give.
    env = {k: v for k, v in os.environ.items() if k != FORK_SERVER_FLAG}
    work, report = tmp_path / "slurm", tmp_path / "slurm-report"
    flags = ["--executor", "slurm", "--slurm-cpus-per-job", "1", "--max-jobs", "2"]
    # The first invocation: one training is cancelled with scancel while its lerobot-train runs.
    first = subprocess.Popen(
        _bench(work, report, *flags), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    )
    victim = "train_focal_cvae_transfer_cube"
    job_file, log = work / "slurm" / "jobs" / f"{victim}.json", work / "logs" / f"{victim}.log"
    deadline = time.time() + 900
    while not (job_file.exists() and log.exists() and "lerobot-train" in log.read_text()):
        assert first.poll() is None, first.stderr.read()[-4000:]
        assert time.time() < deadline, "the training job never started"
        time.sleep(0.2)
    cancelled = json.loads(job_file.read_text())["job_id"]
    subprocess.run(["scancel", cancelled], check=True)
    _, stderr = first.communicate(timeout=1200)
    assert first.returncode == 1, stderr[-4000:]
    status = json.loads((work / "status.json").read_text())
    assert status["train/focal_cvae/transfer_cube"]["status"] == "failed"
    assert "run the bench again to resume" in status["train/focal_cvae/transfer_cube"]["error"]
    assert status["eval/focal_cvae/transfer_cube/normal"]["status"] == "skipped"
    finished = {
        path.name: json.loads(path.read_text())["job_id"]
        for path in (work / "slurm" / "jobs").iterdir()
        if path.name != f"{victim}.json"
    }
    # The next invocation resumes it, and runs nothing that had finished.
    second = subprocess.run(
        _bench(work, report, *flags), capture_output=True, text=True, timeout=1200, env=env
    )
    assert second.returncode == 0, second.stderr[-4000:]
    jobs = {path.name: json.loads(path.read_text())["job_id"] for path in (work / "slurm" / "jobs").iterdir()}
    assert jobs[f"{victim}.json"] != cancelled
    resubmitted = [name for name, job in finished.items() if jobs[name] != job]
    skipped_before = {
        f"{name.replace('/', '_')}.json" for name, s in status.items() if s["status"] in ("skipped", "failed")
    }
    assert set(resubmitted) <= skipped_before, resubmitted
    # The local reference, on the jobs' recordings (the demo fingerprint in both reports' provenance):
    # every other stage again in one bench process, its CLIs forked from the fork server.
    local, local_report = tmp_path / "local", tmp_path / "local-report"
    shutil.copytree(work / "datasets", local / "datasets")
    again = subprocess.run(_bench(local, local_report), capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stderr[-4000:]
    assert "done: record" not in again.stderr and "done: train/focal_cvae" in again.stderr
    assert _tables(report) == _tables(local_report)
    fingerprints = [
        {
            run: p["demo_fingerprint"]
            for run, p in json.loads((r / "results.json").read_text())["provenance"].items()
        }
        for r in (report, local_report)
    ]
    assert fingerprints[0] == fingerprints[1] and all(fingerprints[0].values())
