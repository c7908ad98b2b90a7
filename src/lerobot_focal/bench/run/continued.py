"""The runs a new work dir does not run again because a report it continues finished them
(`lerobot-focal-bench --include-report`, `continued_runs`)."""

from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.workdir import ROLLOUT_STAGE_PREFIXES, run_label_of


def continued_runs(bench: Benchmark, included: list[dict]) -> set[str]:
    """Labels of the runs of `bench` that an included report finished and the work dir has not started:
    every rollout stage of the run that `bench` plans (its training and every evaluation) is done in one
    report, and the work dir has neither a stage status nor a training folder of it. These runs are not
    run again; their held-out scoring (offline stages) needs their checkpoints, so a report that lacks
    it goes without."""
    if not included:
        return set()
    own = {label for name in bench.status if (label := run_label_of(name)) is not None}
    own |= {run.label for run in bench.runs if bench.train_dir(run).exists()}
    planned: dict[str, set[str]] = {}
    for stage in bench.plan():
        if stage.name.partition("/")[0] in ROLLOUT_STAGE_PREFIXES and (label := run_label_of(stage.name)):
            planned.setdefault(label, set()).add(stage.name)
    finished = [{n for n, s in r.get("status", {}).items() if s.get("status") == "done"} for r in included]
    return {
        label
        for label, names in planned.items()
        if label not in own and any(names <= done for done in finished)
    }
