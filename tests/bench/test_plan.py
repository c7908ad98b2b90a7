"""`--plan`: the campaign's stages, and its core-hours from measured stage times."""

import subprocess
import sys
from dataclasses import replace

from lerobot_focal.bench.plan import describe_plan, measured_rates, stage_rate
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.policy.presets import resolved_policy_fields
from tests.bench.curve_preset import SMALL, study_preset


def _smoke_stages(tmp_path):
    preset = replace(SMALL, seeds=(1000, 2000), eval_checkpoints=2)
    runs = preset.runs()
    return preset, runs, Benchmark(preset, runs, tmp_path).plan()


def test_rates_are_seconds_per_unit_of_finished_stages_and_fill_in_by_kind(tmp_path):
    preset, runs, stages = _smoke_stages(tmp_path)
    status = {
        "train/act/transfer_cube": {"status": "done", "seconds": 40.0},  # 4 steps
        "train/act~seed2000/transfer_cube": {"status": "done", "seconds": 56.0},
        "eval/act/transfer_cube/normal": {"status": "done", "seconds": 9.0},  # 1 episode
        "train/focal_cvae/transfer_cube": {"status": "failed", "seconds": 3.0},  # not a measurement
        "train/not_in_this_plan/transfer_cube": {"status": "done", "seconds": 1.0},
    }
    rates = measured_rates(stages, [status])
    assert rates == {"train:act": ((40 + 56) / 8, 2, False), "eval:act": (9.0, 1, False)}
    assert stage_rate("train:focal_cvae", rates) == (12.0, "assumed: the slowest measured of its kind")
    assert stage_rate("record", rates)[0] is None
    text = describe_plan(preset, runs, stages, rates, processes=2)
    trainings = [s for s in stages if s.rate_key.startswith("train:")]
    evaluations = [s for s in stages if s.rate_key.startswith("eval:")]
    hours = (12.0 * sum(s.units for s in trainings) + 9.0 * sum(s.units for s in evaluations)) / 3600
    assert f"**{hours:.1f}**" in text
    assert f"| train | {len(trainings)} | {len(trainings)} |" in text
    assert f"- {int(sum(s.units for s in evaluations))} evaluation episodes in all." in text
    assert "| record | 1 | 1 | 0.00 + ? |" in text  # no record time measured: not hidden as zero
    assert f"At least {hours / 2:.1f} h of wall time still to run" in text  # a floor, not an estimate
    known = {
        **rates,
        **{s.rate_key: (0.0, 1, True) for s in stages if s.rate_key and s.rate_key not in rates},
    }
    assert "About " in describe_plan(preset, runs, stages, known, processes=2)


def test_a_rate_timed_on_this_cpu_leaves_out_the_stages_timed_on_another(tmp_path):
    preset, runs, stages = _smoke_stages(tmp_path)
    here, there = "AMD EPYC (avx512_bf16)", "Intel Xeon (amx_bf16, avx512_bf16)"
    status = {
        "train/act/transfer_cube": {"status": "done", "seconds": 8.0, "cpu": there},  # 4 steps
        "train/act~seed2000/transfer_cube": {"status": "done", "seconds": 20.0, "cpu": here},
        "train/focal_cvae/transfer_cube": {"status": "done", "seconds": 12.0},  # CPU not recorded
        "eval/act/transfer_cube/normal": {"status": "done", "seconds": 9.0, "cpu": there},  # 1 episode
    }
    rates = measured_rates(stages, [status], cpu=here)
    assert rates == {
        "train:act": (5.0, 1, True),
        "train:focal_cvae": (3.0, 1, False),
        "eval:act": (9.0, 1, False),
    }
    assert stage_rate("train:act", rates) == (5.0, "measured on 1 stage(s) on this CPU")
    assert stage_rate("eval:act", rates) == (9.0, "measured on 1 stage(s) on other or unrecorded CPUs")
    # The report written from a work dir holds the same timings: they count once.
    assert measured_rates(stages, [status, dict(status)], cpu=here) == rates
    # Without a CPU to prefer, every timed stage counts.
    assert measured_rates(stages, [status])["train:act"] == (28.0 / 8, 2, False)


def test_stages_of_another_task_give_rates_when_they_recorded_their_units(tmp_path):
    preset, runs, stages = _smoke_stages(tmp_path)  # transfer cube
    pilot = {
        "train/act/insertion": {"status": "done", "seconds": 24.0, "units": 12},
        "eval/act/insertion/normal": {"status": "done", "seconds": 40.0, "units": 20},
        "train/focal_cvae/insertion": {"status": "done", "seconds": 30.0},  # units not recorded
    }
    assert measured_rates(stages, [pilot]) == {"train:act": (2.0, 1, False), "eval:act": (2.0, 1, False)}


def test_runs_of_another_seed_or_training_scene_give_their_contenders_rates(tmp_path):
    preset = replace(SMALL, seeds=(1000,))  # runs labelled "act", "focal_cvae": no seed, normal demos
    stages = Benchmark(preset, preset.runs(), tmp_path).plan()
    campaign = {
        "train/act@background_color~seed3000/insertion": {"status": "done", "seconds": 30.0, "units": 10},
        "eval/act~seed2000/insertion/normal": {"status": "done", "seconds": 50.0, "units": 10},
        "train/focal_cvae~seed2000/transfer_cube": {"status": "done", "seconds": 8.0, "units": 4},
    }
    assert measured_rates(stages, [campaign]) == {
        "train:act": (3.0, 1, False),
        "eval:act": (5.0, 1, False),
        "train:focal_cvae": (2.0, 1, False),
    }


def _plan(work, *args: str) -> str:
    """What `lerobot-focal-bench ... --plan --work-dir work` prints; it must succeed."""
    cmd = [sys.executable, "-m", "lerobot_focal.cli.bench", *args, "--plan", "--work-dir", str(work)]
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


def test_cpu_plan_lists_the_campaign_and_its_comparisons(tmp_path):
    out = _plan(tmp_path, "--preset", "cpu")
    assert "| act_trainable_norm | 1000, 2000, 3000 | normal, background_color | 4000 | 6 |" in out
    assert "| act | 1000 | normal, background_color | 4000 | 2 |" in out
    assert "checkpoints [3000, 3500, 4000] x 10 episodes" in out
    assert "| Table 6, cube, + depth | focal_cvae | act_depth_trainable_norm | background_color |" in out
    assert not (tmp_path / "status.json").exists()  # it ran nothing


def test_a_study_preset_file_plans_its_pilot_rows(tmp_path, monkeypatch):
    monkeypatch.delenv("LEROBOT_FOCAL_PILOTS", raising=False)
    out = _plan(tmp_path, "--preset", "studies/presets/cpu_screen.yaml", "--seeds", "1000")
    assert "| focal_cvae_gate_embed | 1000 | normal | 2000 | 1 |" in out
    bad = subprocess.run(
        [sys.executable, "-m", "lerobot_focal.cli.bench", "--preset", "cpu_screen", "--plan"],
        capture_output=True,
        text=True,
    )
    assert (
        bad.returncode == 2 and "or a preset file (.yaml), e.g. studies/presets/cpu_screen.yaml" in bad.stderr
    )


def test_a_slurm_plan_lists_the_jobs_and_what_each_requests(tmp_path):
    out = _plan(
        tmp_path,
        *("--preset", "smoke", "--executor", "slurm"),
        *("--slurm-partition", "gpu", "--slurm-gpus-per-job", "2", "--slurm-cpus-per-job", "3"),
        *("--slurm-time", "90", "--max-jobs", "5"),
    )
    # The smoke preset: 6 runs (two rivals with two seeds, ACT + depth in two training scenes); 4
    # recordings (demos and held-out demos, in both training scenes), which ask for no GPU.
    assert "| train | 6 | a SLURM job on partition gpu: 3 CPU(s), 2 GPU(s), 90 min |" in out
    assert "| record | 4 | a SLURM job on partition gpu: 3 CPU(s), 0 GPU(s), 90 min |" in out
    assert "At most 5 jobs are queued or running at once" in out
    assert "with 5 processes" in out  # the wall time of 5 jobs side by side
    assert not (tmp_path / "status.json").exists() and not (tmp_path / "slurm").exists()


def test_a_seed_selection_keeps_the_preset_order_of_those_seeds():
    from lerobot_focal.bench.presets import get_preset

    preset = get_preset("cpu")
    runs = preset.runs(seeds=(2000,))
    assert {run.seed for run in runs} == {2000}
    assert [r.label for r in runs] == [r.label for r in preset.runs() if r.seed == 2000]
    assert "act" not in {r.contender for r in runs}  # the reference contender has its first seed only


def test_the_insertion_pilot_trains_both_to_12000_and_rolls_each_out_at_three_steps(tmp_path):

    preset = study_preset("insertion_pilot")
    runs = preset.runs()
    assert [(r.task, r.contender, r.train_scene, r.seed) for r in runs] == [
        ("insertion", "act_trainable_norm", "normal", 1000),
        ("insertion", "focal_cvae", "normal", 1000),
    ]
    bench = Benchmark(preset, runs, tmp_path)
    stages = {s.name: s for s in bench.plan()}
    assert {n for n in stages if n.startswith("train/")} == {
        "train/act_trainable_norm/insertion",
        "train/focal_cvae/insertion",
    }
    assert all(stages[f"train/{c}/insertion"].units == 12_000 for c in ("act_trainable_norm", "focal_cvae"))
    assert sorted(n for n in stages if n.startswith("curve/")) == sorted(
        f"curve/{c}/insertion/{step}"
        for c in ("act_trainable_norm", "focal_cvae")
        for step in (4000, 8000, 12000)
    )
    # The primary cell is the budget checkpoint's 20 normal episodes: the curve's last point again, so the
    # bench runs those rollouts once (Benchmark._lerobot_eval).
    assert [n for n in stages if n.startswith(("eval/", "eval-severity/"))] == [
        "eval/act_trainable_norm/insertion/normal",
        "eval/focal_cvae/insertion/normal",
    ]
    assert preset.eval_episodes == preset.rollout_curve_episodes == 20
    assert not [n for n in stages if n.startswith("offline-shift/")]


def test_a_fresh_work_dir_is_planned_from_the_committed_reports_calibrated_to_this_cpu(tmp_path, monkeypatch):
    from lerobot_focal.bench import plan
    from lerobot_focal.bench.presets import get_preset

    preset = get_preset("cpu")
    runs = preset.runs(contenders=("focal_cvae", "act"))
    stages = Benchmark(preset, runs, tmp_path).plan()
    reference = {
        "train/focal_cvae/transfer_cube": {"status": "done", "seconds": 2000.0, "units": 4000, "cpu": "A"}
    }
    reference["train/act/transfer_cube"] = {"status": "done", "seconds": 800.0, "units": 4000, "cpu": "B"}
    reference["eval/act/transfer_cube/normal"] = {"status": "done", "seconds": 60.0, "units": 10, "cpu": "B"}
    monkeypatch.setattr(plan, "reference_statuses", lambda: [reference])
    rates = plan.plan_rates(stages, [], "A", lambda contender: {"act": 0.5}.get(contender))
    # Timed on this CPU ("A"): as it is; on another ("B"): scaled by the calibration's factor.
    assert stage_rate("train:focal_cvae", rates) == (
        0.5,
        "from 1 stage(s) of the committed reports, on this CPU",
    )
    assert stage_rate("train:act", rates) == (
        0.1,
        "from 1 stage(s) of the committed reports on other CPUs, x0.50 by calibration",
    )
    assert stage_rate("eval:act", rates)[0] == 3.0
    # The work dir's own measurement wins over the reports'.
    own = {"train/act/transfer_cube": {"status": "done", "seconds": 400.0, "units": 4000, "cpu": "A"}}
    assert stage_rate("train:act", plan.plan_rates(stages, [own], "A"))[0] == 0.1


def test_the_shipped_reference_timings_plan_the_cpu_preset_out_of_the_box(tmp_path):
    from lerobot_focal.bench.plan import plan_rates, reference_statuses
    from lerobot_focal.bench.presets import get_preset

    preset = get_preset("cpu")
    runs = preset.runs()
    stages = Benchmark(preset, runs, tmp_path).plan()
    assert reference_statuses()  # shipped with the package (scripts/reference_timings.py)
    rates = plan_rates(stages, [], cpu=None, speed_factor=None)
    for contender in preset.contenders:
        rate, how = stage_rate(f"train:{contender}", rates)
        assert rate and 0.05 < rate < 5 and "committed reports" in how, (contender, how)
    assert "At least" not in describe_plan(preset, runs, stages, rates)  # every kind has a rate


def test_calibration_times_a_contender_at_the_presets_size():
    from lerobot_focal.bench.contenders import get_contender
    from lerobot_focal.bench.run.calibrate import build_policy, seconds_per_step

    for name in ("focal_cvae", "act_depth_trainable_norm", "act"):
        policy = build_policy(get_contender(name), SMALL)
        assert policy.config.dim_model == resolved_policy_fields(SMALL.policy_preset)["dim_model"] == 32
    seconds = seconds_per_step(get_contender("focal_cvae"), SMALL, steps=1)
    assert 0 < seconds < 30
