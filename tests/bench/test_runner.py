"""Stage bookkeeping of the benchmark: resume from what is done, report failures, skip dependants."""

import json

from lerobot_focal.bench.presets import SMOKE
from lerobot_focal.bench.runner import Benchmark, Stage


def _stage(tmp_path, name, needs=(), fail=False, calls=None):
    marker = tmp_path / f"{name.replace('/', '_')}.done"

    def run(log):
        calls.append(name)
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(f"running {name}\n")
        if fail:
            raise RuntimeError(f"{name} broke")
        marker.write_text("ok")

    return Stage(name, "train", marker.exists, run, list(needs))


def test_done_stages_are_skipped_failures_recorded_and_dependants_skipped(tmp_path):
    calls: list[str] = []
    stages = [
        _stage(tmp_path, "record/a", calls=calls),
        _stage(tmp_path, "train/x", needs=["record/a"], fail=True, calls=calls),
        _stage(tmp_path, "eval/x", needs=["train/x"], calls=calls),
        _stage(tmp_path, "train/y", needs=["record/a"], calls=calls),
    ]
    (tmp_path / "record_a.done").write_text("from an earlier sitting")
    bench = Benchmark(SMOKE, SMOKE.runs(), tmp_path / "work")
    bench.execute(stages)
    assert calls == ["train/x", "train/y"]  # record/a was done, eval/x depends on the failure
    status = json.loads((tmp_path / "work" / "status.json").read_text())
    assert status["record/a"]["status"] == "done"
    assert status["train/x"]["status"] == "failed" and "train/x broke" in status["train/x"]["error"]
    assert status["train/x"]["log"].endswith("train_x.log")
    assert status["eval/x"] == {"status": "skipped", "reason": "needs failed stage(s) ['train/x']"}
    assert status["train/y"]["status"] == "done"

    # Started again: only the failed stage and its dependant run.
    calls.clear()
    stages[1] = _stage(tmp_path, "train/x", needs=["record/a"], calls=calls)
    Benchmark(SMOKE, SMOKE.runs(), tmp_path / "work").execute(stages)
    assert calls == ["train/x", "eval/x"]


def test_plan_orders_recordings_before_their_runs(tmp_path):
    names = [s.name for s in Benchmark(SMOKE, SMOKE.runs(), tmp_path).plan()]
    assert names[0] == "record/transfer_cube/normal"
    assert names.index("view/transfer_cube/normal/rgb") < names.index("train/act/transfer_cube")
    assert names.index("train/act/transfer_cube") < names.index("eval/act/transfer_cube/normal")
    assert len(names) == len(set(names))
