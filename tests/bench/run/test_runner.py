"""Stage bookkeeping of the benchmark: resume from what is done, report failures, skip dependants."""

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from lerobot_focal.bench.presets import get_preset
from lerobot_focal.bench.run import runner
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.run.scheduler import Stage, StageError, after_their_needs, core
from lerobot_focal.bench.run.stages import measurement_stages, offline_stages
from tests.bench.curve_preset import SMALL

# The training stages here run with `run_logged` replaced, on no recorded demos.
pytestmark = pytest.mark.usefixtures("demos_without_files")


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
    (tmp_path / "record_a.done").write_text("from an earlier invocation")
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path / "work")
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
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(stages)
    assert calls == ["train/x", "eval/x"]


def test_a_stage_without_its_inputs_stays_pending(tmp_path):
    # e.g. `--only 'offline/*'` before a run has any checkpoint: pending, not failed.
    calls: list[str] = []
    inputs = tmp_path / "checkpoint"
    stage = _stage(tmp_path, "offline/x", needs=["train/x"], calls=calls)
    stage.ready = inputs.exists
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute([stage])
    assert calls == [] and not (tmp_path / "work" / "status.json").exists()
    inputs.write_text("now there")
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute([stage])
    assert calls == ["offline/x"]
    assert json.loads((tmp_path / "work" / "status.json").read_text())["offline/x"]["status"] == "done"


def test_a_selected_stage_waits_for_unselected_needs(tmp_path):
    # `--only 'train/x/*'` before the view it trains on exists: pending, not a failed lerobot-train.
    calls: list[str] = []
    stages = [
        _stage(tmp_path, "view/a", calls=calls),
        _stage(tmp_path, "train/x", needs=["view/a"], calls=calls),
    ]
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(stages, only=["train/*"])
    assert calls == [] and not (tmp_path / "work" / "status.json").exists()
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(stages, only=["view/*"])
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(stages, only=["train/*"])
    assert calls == ["view/a", "train/x"]
    # Several globs select the stages matching any of them, in the plan's order.
    more = [_stage(tmp_path, name, calls=calls) for name in ("view/b", "train/y", "eval/y")]
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(more, only=["eval/*", "view/*"])
    assert calls[2:] == ["view/b", "eval/y"]


def test_plan_orders_recordings_before_their_runs(tmp_path):
    names = [s.name for s in Benchmark(SMALL, SMALL.runs(), tmp_path).plan()]
    assert names[0] == "record/transfer_cube/normal"
    assert names.index("view/transfer_cube/normal/rgb") < names.index("train/act/transfer_cube")
    assert names.index("train/act/transfer_cube") < names.index("eval/act/transfer_cube/normal")
    assert len(names) == len(set(names))


def test_a_runs_scoring_comes_right_after_its_training_before_the_next_run_trains(tmp_path):
    """A work dir lost mid-campaign keeps the held-out curves of every run that finished: each run's
    offline scoring and cost measurement follow its training, not the whole campaign."""
    preset = get_preset("cpu")
    bench = Benchmark(preset, preset.runs(), tmp_path)
    plan = bench.plan()
    scoring = offline_stages(bench, tmp_path / "o.json", tmp_path / "s.json")
    scoring += measurement_stages(bench, tmp_path / "m.json")
    names = [s.name for s in after_their_needs(plan, scoring)]
    assert sorted(names) == sorted(s.name for s in plan + scoring)  # nothing lost, nothing twice
    assert [n for n in names if n in {s.name for s in plan}] == [s.name for s in plan]  # plan order kept
    trainings = [i for i, n in enumerate(names) if n.startswith("train/")]
    for stage in scoring:
        train = next(n for n in stage.needs if n.startswith("train/"))
        at, trained = names.index(stage.name), names.index(train)
        following = [i for i in trainings if i > trained]
        assert at > trained and (not following or at < following[0]), (stage.name, names[trained:at])
    # offline/* of the first run comes before its evaluations (the cheap signal first).
    first = plan[[s.kind for s in plan].index("train")].name.removeprefix("train/")
    assert names.index(f"offline/{first}") < names.index(f"eval/{first}/normal")


def test_a_scoring_stage_without_a_planned_need_goes_last(tmp_path):
    calls: list[str] = []
    plan = [_stage(tmp_path, "train/x", calls=calls), _stage(tmp_path, "train/y", calls=calls)]
    scoring = [
        _stage(tmp_path, "measure/z", needs=["train/elsewhere"], calls=calls),
        _stage(tmp_path, "offline/x", needs=["record/a", "train/x"], calls=calls),
    ]
    ordered = [s.name for s in after_their_needs(plan, scoring)]
    assert ordered == ["train/x", "offline/x", "train/y", "measure/z"]
    assert [s.name for s in after_their_needs([], scoring)] == ["measure/z", "offline/x"]


def test_heldout_recordings_and_checkpoints_of_the_curve(tmp_path, monkeypatch):
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path)
    stages = {s.name: s for s in bench.plan()}
    assert bench.heldout_recording("transfer_cube", "normal") == (
        tmp_path / "datasets" / "aloha_transfer_cube_normal_heldout1ep_48x64"
    )
    # The training scene's held-out demos, and (shifted_heldout_every) the other evaluation scene's.
    assert {n for n in stages if "heldout" in n} == {
        f"{kind}/transfer_cube/{scene}{view}"
        for scene in ("normal", "background_color")
        for kind, view in (("record-heldout", ""), ("view-heldout", "/rgb"), ("view-heldout", "/depth_rgb"))
    }
    assert stages["view-heldout/transfer_cube/normal/rgb"].needs == ["record-heldout/transfer_cube/normal"]
    act = next(r for r in bench.runs if r.contender == "act")
    assert bench.heldout_needs(act) == [
        "record-heldout/transfer_cube/normal",
        "view-heldout/transfer_cube/normal/rgb",
    ]
    assert bench.shifted_scenes(act) == ["background_color"]
    assert bench.heldout_needs(act, "background_color") == [
        "record-heldout/transfer_cube/background_color",
        "view-heldout/transfer_cube/background_color/rgb",
    ]

    commands = []
    monkeypatch.setattr(runner, "run_logged", lambda cmd, log: commands.append(cmd))
    for name in ("record/transfer_cube/normal", "record-heldout/transfer_cube/normal"):
        stages[name].run(tmp_path / "log")
    train, heldout = commands
    flag = lambda cmd, name: cmd[cmd.index(name) + 1]  # noqa: E731
    assert (flag(train, "--num-episodes"), flag(train, "--seed")) == ("2", "0")
    assert (flag(heldout, "--num-episodes"), flag(heldout, "--seed")) == ("1", "10000")
    assert flag(heldout, "--root") == str(bench.heldout_recording("transfer_cube", "normal"))

    def rest(cmd):  # the command without the flags that differ on purpose
        drop = {
            i + k for i, a in enumerate(cmd) if a in ("--num-episodes", "--seed", "--root") for k in (0, 1)
        }
        return [a for i, a in enumerate(cmd) if i not in drop]

    assert rest(train) == rest(heldout) and "--cameras" in rest(train)  # same cameras, size and workers

    with pytest.raises(StageError, match="stopped at step 0"):
        stages["train/focal_cvae/transfer_cube"].run(tmp_path / "log")
    assert f"--save_freq={SMALL.steps // SMALL.curve_points}" in commands[-1]
    # Its record was written before lerobot-train started, beside the folder lerobot-train creates.
    train_dir = bench.train_dir(next(r for r in bench.runs if r.label == "focal_cvae"))
    record = json.loads(train_dir.with_name(train_dir.name + ".training-provenance.json").read_text())
    assert f"--dataset.root={record['demos']}" in commands[-1] and not train_dir.exists()


def test_rollout_curve_stages_evaluate_the_reference_run_at_each_checkpoint(tmp_path, monkeypatch):
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path)
    stages = {s.name: s for s in bench.plan()}
    curve = [n for n in stages if n.startswith("curve/")]
    # ACT's (the budget) and the compared focal_cvae's, both of their normal-demo runs only.
    assert sorted(curve) == [f"curve/{c}/transfer_cube/{s}" for c in ("act", "focal_cvae") for s in (2, 4)]
    names = list(stages)
    for contender in ("act", "focal_cvae"):
        points = [names.index(f"curve/{contender}/transfer_cube/{s}") for s in (2, 4)]
        assert names.index(f"train/{contender}/transfer_cube") < points[0] < points[1]
    assert stages["curve/focal_cvae/transfer_cube/4"].needs == ["train/focal_cvae/transfer_cube"]
    # With two seeds, the first seed of the two curve policies draws the curves; other runs never do.
    two_seeds = dataclasses.replace(SMALL, seeds=(1000, 2000), contenders=("act", "focal_cvae", "baseline"))
    plan = Benchmark(two_seeds, two_seeds.runs(), tmp_path).plan()
    assert sorted(n for n in (s.name for s in plan) if n.startswith("curve/")) == [
        f"curve/{c}/transfer_cube/{s}" for c in ("act", "focal_cvae") for s in (2, 4)
    ]

    stage = stages["curve/act/transfer_cube/2"]
    assert stage.needs == ["train/act/transfer_cube"] and not stage.ready() and not stage.done()
    act = next(r for r in bench.runs if r.contender == "act")
    model = bench.train_dir(act) / "checkpoints" / "000002" / "pretrained_model"
    model.mkdir(parents=True)
    (model / "config.json").write_text("{}")
    assert stage.ready()

    out = bench.curve_dir(act, 2)
    commands = []

    def fake_eval(cmd, log):  # what lerobot-eval leaves behind
        commands.append(cmd)
        partial = Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])
        partial.mkdir(parents=True)
        (partial / "eval_info.json").write_text("{}")

    monkeypatch.setattr(runner, "run_logged", fake_eval)
    stage.run(tmp_path / "log")
    (cmd,) = commands
    assert f"--policy.path={model}" in cmd and "--env.scene=normal" in cmd
    assert f"--eval.n_episodes={SMALL.rollout_curve_episodes}" in cmd and "--seed=100000" in cmd
    assert out == tmp_path / "curve" / "000002" / "act" / "AlohaTransferCube-v0" / "normal"
    assert stage.done() and json.loads((out / "eval_env.json").read_text())["scene"] == "normal"


def test_rollouts_asked_for_twice_run_once(tmp_path, monkeypatch):
    """The rollout curve's point at the budget and the primary cell's budget checkpoint are the same
    rollouts here (one checkpoint, scene, episode count and seed): lerobot-eval runs once, and again
    once the checkpoint is saved anew."""
    bench = Benchmark(SMALL, SMALL.runs(contenders=("act",)), tmp_path)
    stages = {s.name: s for s in bench.plan()}
    act = bench.runs[0]
    model = bench.train_dir(act) / "checkpoints" / "000004" / "pretrained_model"
    model.mkdir(parents=True)
    (model / "config.json").write_text("{}")
    (model / "model.safetensors").write_bytes(b"weights")
    commands = []

    def fake_eval(cmd, log):
        commands.append(cmd)
        partial = Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])
        partial.mkdir(parents=True)
        (partial / "eval_info.json").write_text(json.dumps({"run": len(commands)}))

    monkeypatch.setattr(runner, "run_logged", fake_eval)
    curve, primary = stages["curve/act/transfer_cube/4"], stages["eval/act/transfer_cube/normal"]
    curve.run(bench.log(curve.name))
    primary.run(bench.log(primary.name))
    assert len(commands) == 1 and primary.done()
    out = bench.eval_dir(act, "normal")
    assert json.loads((out / "eval_info.json").read_text()) == {"run": 1}
    assert json.loads((out / "eval_env.json").read_text())["scene"] == "normal"
    # Another scene is other rollouts.
    secondary = stages["eval/act/transfer_cube/background_color"]
    secondary.run(bench.log(secondary.name))
    assert len(commands) == 2
    # Retrained: the saved weights changed, so the rollouts run again.
    shutil.rmtree(out)
    (model / "model.safetensors").write_bytes(b"other weights")
    primary.run(bench.log(primary.name))
    assert len(commands) == 3 and json.loads((out / "eval_info.json").read_text()) == {"run": 3}


def test_an_interrupted_training_resumes_into_its_current_folder(tmp_path, monkeypatch):
    # e.g. a work dir moved or a run renamed since it started: checkpoints keep going where they are.
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path)
    act = next(r for r in bench.runs if r.contender == "act")
    last = bench.train_dir(act) / "checkpoints" / "last"
    (last / "training_state").mkdir(parents=True)
    (last / "training_state" / "training_step.json").write_text(json.dumps({"step": 2}))
    commands = []
    monkeypatch.setattr(runner, "run_logged", lambda cmd, log: commands.append(cmd))
    stage = {s.name: s for s in bench.plan()}["train/act/transfer_cube"]
    assert not stage.done() and stage.progress() == 2  # the steps it resumes from
    with pytest.raises(StageError, match="stopped at step 2 of 4"):
        stage.run(tmp_path / "log")
    (cmd,) = commands
    assert "--resume=true" in cmd and f"--steps={SMALL.steps}" in cmd
    assert f"--output_dir={bench.train_dir(act)}" in cmd
    assert f"--config_path={last / 'pretrained_model' / 'train_config.json'}" in cmd


def test_a_resumed_stage_records_the_units_of_its_invocation_and_plan_rates_read_them(tmp_path):
    from lerobot_focal.bench.plan import measured_rates
    from lerobot_focal.cpu_features import cpu_description

    trained = {"steps": 1500}  # saved by an invocation that was stopped

    def run(log):
        trained["steps"] = 4000

    stage = Stage(
        "train/x",
        "train",
        lambda: trained["steps"] >= 4000,
        run,
        rate_key="train:x",
        units=4000,
        progress=lambda: trained["steps"],
    )
    Benchmark(SMALL, SMALL.runs(), tmp_path).execute([stage])
    entry = json.loads((tmp_path / "status.json").read_text())["train/x"]
    assert entry["status"] == "done" and entry["units"] == 2500
    assert entry["cpu"] == cpu_description()  # the CPU its seconds were timed on
    entry["seconds"] = 1000.0
    # 1000 s / 2500 steps
    assert measured_rates([stage], [{"train/x": entry}]) == {"train:x": (0.4, 1, False)}
    assert measured_rates([stage], [{"train/x": entry}], cpu_description()) == {"train:x": (0.4, 1, True)}
    del entry["units"]  # a status written before units were recorded: the stage's full units
    assert measured_rates([stage], [{"train/x": entry}]) == {"train:x": (0.25, 1, False)}


def test_a_stage_run_whole_records_its_units_so_another_presets_plan_reads_its_rate(tmp_path):
    from lerobot_focal.bench.plan import measured_rates

    def stage(units):
        return Stage("eval/x", "eval", lambda: False, lambda log: None, rate_key="eval:x", units=units)

    Benchmark(SMALL, SMALL.runs(), tmp_path).execute([stage(20)])  # a pilot's 20 episodes
    entry = json.loads((tmp_path / "status.json").read_text())["eval/x"]
    assert entry["units"] == 20
    entry["seconds"] = 300.0
    # Planned where the stage holds 10 episodes: 15 s per episode, not 30.
    assert measured_rates([stage(10)], [{"eval/x": entry}]) == {"eval:x": (15.0, 1, False)}


def test_runs_are_evaluated_at_the_budget_even_when_trained_beyond_it(tmp_path):
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path)
    act = next(r for r in bench.runs if r.contender == "act")
    checkpoints = bench.train_dir(act) / "checkpoints"
    (checkpoints / "last" / "pretrained_model").mkdir(parents=True)
    assert bench.checkpoint(act) == checkpoints / "last" / "pretrained_model"  # no budget checkpoint yet
    (checkpoints / f"{SMALL.steps:06d}" / "pretrained_model").mkdir(parents=True)
    assert bench.checkpoint(act) == checkpoints / "000004" / "pretrained_model"


def test_every_seed_is_a_run_and_every_run_is_evaluated_at_its_last_k_checkpoints(tmp_path, monkeypatch):
    from dataclasses import replace

    from lerobot_focal.bench.presets import contender_of, same_demos_label, seed_of
    from lerobot_focal.bench.run import runner as runner_module

    preset = replace(SMALL, seeds=(1000, 2000), eval_checkpoints=2, curve_points=2)
    runs = preset.runs(contenders=("act", "focal_cvae"))
    # Seed-major: a campaign cut short holds whole replicates.
    assert [r.label for r in runs] == ["act", "focal_cvae", "act~seed2000", "focal_cvae~seed2000"]
    assert contender_of("focal_cvae@background_color~seed2000") == "focal_cvae"
    assert seed_of("focal_cvae~seed2000") == 2000 and seed_of("act") == 1000
    assert same_demos_label("act", "focal_cvae@dim~seed2000") == "act@dim~seed2000"
    assert preset.eval_steps() == (2, 4)
    bench = Benchmark(preset, runs, tmp_path)
    stages = {s.name: s for s in bench.plan()}
    # The budget's checkpoint and the one before it in the training scene (the primary cell), the budget's
    # alone in the others, for each seed.
    for label in ("act", "act~seed2000"):
        assert {f"eval/{label}/transfer_cube/normal", f"eval/{label}/transfer_cube/normal/2"} <= set(stages)
        assert f"eval/{label}/transfer_cube/background_color" in stages
        assert f"eval/{label}/transfer_cube/background_color/2" not in stages
    # The curve is drawn from the first seed only.
    assert not any(n.startswith("curve/act~seed2000") for n in stages)
    commands = {}
    monkeypatch.setattr(runner_module, "run_logged", lambda cmd, log: commands.setdefault(log.stem, cmd))
    for name in (
        "train/act/transfer_cube",
        "train/act~seed2000/transfer_cube",
        "eval/act/transfer_cube/normal/2",
    ):
        with pytest.raises(runner_module.StageError):  # nothing ran: the stage says so
            stages[name].run(bench.log(name))
    assert "--seed=1000" in commands["train_act_transfer_cube"]
    assert "--seed=2000" in commands["train_act~seed2000_transfer_cube"]
    evaluated = commands["eval_act_transfer_cube_normal_2"]
    assert any(a.endswith("checkpoints/000002/pretrained_model") for a in evaluated)
    assert "--seed=100000" in evaluated  # the same environment seeds for every checkpoint and contender
    with pytest.raises(ValueError, match="eval_checkpoints"):
        replace(SMALL, eval_checkpoints=3, curve_points=2)


def _shared_stages(tmp_path):
    """Stages that take a moment and log which process ran them: two trainings, each with two evaluations."""
    import os
    import time as time_module

    def stage(name, needs=()):
        marker = tmp_path / f"{name.replace('/', '_')}.done"

        def run(log):
            with (tmp_path / "ran.txt").open("a") as file:
                file.write(f"{name} {os.getpid()}\n")
            time_module.sleep(0.4)
            marker.write_text("ok")

        return Stage(name, "train", marker.exists, run, list(needs))

    return [
        stage("train/a"),
        stage("eval/a/1", ["train/a"]),
        stage("eval/a/2", ["train/a"]),
        stage("train/b"),
        stage("eval/b/1", ["train/b"]),
        stage("eval/b/2", ["train/b"]),
    ]


def _execute_in_child(tmp_path):
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(_shared_stages(tmp_path), poll_s=0.1)


def test_two_processes_on_one_work_dir_run_every_stage_once(tmp_path):
    import multiprocessing

    # Forked: the children start at once with this process's imports instead of importing them again.
    context = multiprocessing.get_context("fork")
    workers = [context.Process(target=_execute_in_child, args=(tmp_path,)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(timeout=60)
        assert worker.exitcode == 0
    ran = [line.split() for line in (tmp_path / "ran.txt").read_text().splitlines()]
    names = [name for name, _ in ran]
    assert sorted(names) == sorted(s.name for s in _shared_stages(tmp_path))  # each once
    assert len({pid for _, pid in ran}) == 2  # and both processes took a share
    # An evaluation ran after its training had finished, whichever process ran either.
    assert names.index("train/a") < names.index("eval/a/1") and names.index("train/b") < names.index(
        "eval/b/2"
    )
    status = json.loads((tmp_path / "work" / "status.json").read_text())
    assert {s["status"] for s in status.values()} == {"done"} and len(status) == 6
    assert not list((tmp_path / "work" / "claims").iterdir())  # every claim released


def test_a_claim_left_by_a_dead_process_is_taken_over(tmp_path):
    import subprocess
    import sys

    bench = Benchmark(SMALL, SMALL.runs(), tmp_path / "work")
    claim = bench.claim_file("train/a")
    claim.parent.mkdir(parents=True)
    claim.write_text("12345\n")  # a killed benchmark's claim file: no process holds its lock
    stages = _shared_stages(tmp_path)[:1]
    bench.execute(stages, poll_s=0.1)
    assert stages[0].done()
    assert not claim.exists()
    # A live process's claim is respected while it holds it, and free once that process is gone.
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, sys, time; f = open(sys.argv[1], 'a'); fcntl.flock(f, fcntl.LOCK_EX); "
            "print('held', flush=True); time.sleep(60)",
            str(claim),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "held\n"
        assert core._held(claim) and not bench._claim("train/a")
    finally:
        holder.kill()
        holder.wait()
    assert not core._held(claim) and bench._claim("train/a")
    assert not bench._held_elsewhere(["train/a"])  # this process's own claim
    bench._release("train/a")
    assert not claim.exists()


def test_robustness_points_roll_the_budget_checkpoint_out_at_each_severity(tmp_path, monkeypatch):
    from dataclasses import replace

    preset = replace(SMALL, robustness_severities=(0.5,))
    bench = Benchmark(preset, preset.runs(contenders=("act",)), tmp_path)
    stages = {s.name: s for s in bench.plan()}
    assert [n for n in stages if n.startswith("eval-severity/")] == [
        "eval-severity/act/transfer_cube/background_color/0.5"
    ]  # the normal-trained run in its other scene only
    commands = {}
    monkeypatch.setattr(runner, "run_logged", lambda cmd, log: commands.setdefault(log.stem, cmd))
    for name in (
        "eval-severity/act/transfer_cube/background_color/0.5",
        "eval/act/transfer_cube/background_color",
    ):
        with pytest.raises(StageError):
            stages[name].run(bench.log(name))
    assert "--env.severity=0.5" in commands["eval-severity_act_transfer_cube_background_color_0.5"]
    assert not any(
        a.startswith("--env.severity") for a in commands["eval_act_transfer_cube_background_color"]
    )
    with pytest.raises(ValueError, match="robustness_severities"):
        replace(SMALL, robustness_severities=(1.0,))


def _pinned_stages(tmp_path, names):
    """Stages that record, in their log, the cores and thread count they ran with and when."""
    import os
    import time as time_module

    def stage(name):
        marker = tmp_path / f"{name.replace('/', '_')}.done"

        def run(log):
            start = time_module.time()
            time_module.sleep(0.6)
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(
                json.dumps(
                    {
                        "cores": sorted(os.sched_getaffinity(0)),
                        "threads": os.environ.get("OMP_NUM_THREADS"),
                        "pid": os.getpid(),
                        "start": start,
                        "end": time_module.time(),
                    }
                )
            )
            if name.endswith("broken"):
                raise StageError("broken on purpose")
            marker.write_text("ok")

        return Stage(name, "train", marker.exists, run)

    return [stage(n) for n in names]


def test_workers_run_stages_at_once_each_pinned_to_its_own_cores(tmp_path):
    import os

    from lerobot_focal.bench.run.scheduler import LocalProcesses

    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip("needs two CPUs")
    bench = Benchmark(SMALL, SMALL.runs(), tmp_path / "work")
    stages = _pinned_stages(tmp_path, ["train/a", "train/b", "train/c", "train/broken"])
    bench.execute(stages, poll_s=0.1, executor=LocalProcesses(2, cpus=cpus[:2]))
    ran = {s.name: json.loads(bench.log(s.name).read_text()) for s in stages}
    assert {tuple(r["cores"]) for r in ran.values()} == {(cpus[0],), (cpus[1],)}
    assert {r["threads"] for r in ran.values()} == {"1"}
    assert len({r["pid"] for r in ran.values()}) == 4 and os.getpid() not in {r["pid"] for r in ran.values()}
    a, b = ran["train/a"], ran["train/b"]
    assert a["start"] < b["end"] and b["start"] < a["end"]  # side by side
    status = json.loads((tmp_path / "work" / "status.json").read_text())
    assert {n: s["status"] for n, s in status.items()} == {
        "train/a": "done",
        "train/b": "done",
        "train/c": "done",
        "train/broken": "failed",
    }
    assert "broken on purpose" in status["train/broken"]["error"]
    assert not list((tmp_path / "work" / "claims").iterdir())


def test_workers_refuse_more_workers_than_cpus(tmp_path):
    from lerobot_focal.bench.run.scheduler import LocalProcesses

    with pytest.raises(ValueError, match=r"--workers 3 needs at least 3 CPUs.*choose --workers 1 to 2"):
        LocalProcesses(3, cpus=[0, 1])


def test_with_workers_a_scoring_stage_waits_for_its_training_and_a_curve_point_does_not(tmp_path):
    """Both are ready once a first checkpoint exists; only the curve point (`starts_early`) starts while
    the training still runs, so the scoring sees every checkpoint."""
    import os
    import time as time_module

    from lerobot_focal.bench.run.scheduler import LocalProcesses

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    checkpoints = tmp_path / "checkpoints"

    def train(log):
        for step in range(1, 7):
            time_module.sleep(0.5)
            checkpoints.mkdir(exist_ok=True)
            (checkpoints / str(step)).write_text("")

    def seen(name):
        def run(log):
            (tmp_path / f"{name}.seen").write_text(" ".join(sorted(p.name for p in checkpoints.iterdir())))

        return run

    def saw(name):
        return (tmp_path / f"{name}.seen").exists

    def has_checkpoint():
        return checkpoints.is_dir() and any(checkpoints.iterdir())

    stages = [
        Stage("train/a", "train", lambda: (checkpoints / "6").exists(), train),
        Stage(
            "curve/a/1",
            "eval",
            saw("curve"),
            seen("curve"),
            ["train/a"],
            ready=has_checkpoint,
            starts_early=True,
        ),
        Stage("offline/a", "measure", saw("offline"), seen("offline"), ["train/a"], ready=has_checkpoint),
    ]
    Benchmark(SMALL, SMALL.runs(), tmp_path / "work").execute(stages, poll_s=0.1, executor=LocalProcesses(2))
    assert (tmp_path / "offline.seen").read_text() == "1 2 3 4 5 6"
    assert "6" not in (tmp_path / "curve.seen").read_text()  # while training went on
