"""The gpu_window preset and `dev/gpu_window/gpu_window.sh`: one 15-minute GPU window, contenders side by
side."""

import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import draccus
import pytest
import torch
from lerobot.configs.default import EvalConfig

from lerobot_focal.bench.presets import CPU, GPU, BenchPreset, get_preset
from lerobot_focal.bench.run import runner, stages
from lerobot_focal.bench.run.datasets import view_root
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.run.scheduler import StageError
from lerobot_focal.bench.run.stages import offline_stages
from tests.bench.curve_preset import study_preset

ROOT = Path(__file__).resolve().parents[3]
GPU_WINDOW = study_preset("gpu_window")

SCRIPT = ROOT / "dev" / "gpu_window" / "gpu_window.sh"


def _plan():
    spec = importlib.util.spec_from_file_location(
        "gpu_window_plan", ROOT / "dev" / "gpu_window" / "gpu_window_plan.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _value(cmd: list[str], flag: str) -> str:
    """The value of `--flag=value` in a command line."""
    (value,) = [a.split("=", 1)[1] for a in cmd if a.startswith(f"{flag}=")]
    return value


def test_gpu_window_preset_is_act_vs_focal_cvae_at_the_cpu_sizes():
    p = GPU_WINDOW
    assert p.name == "gpu_window" and GPU.name == "gpu"  # the full gpu preset stays
    assert p.tasks == ("transfer_cube",) and set(p.contenders) == {"act", "focal_cvae"}
    assert p.eval_scenes == ("normal", "background_color") and p.extra_train_scenes == {}
    # The cpu preset's data and widths, so the two presets' rows compare.
    assert (p.num_demos, p.height, p.width, p.policy_preset) == (
        CPU.num_demos,
        CPU.height,
        CPU.width,
        CPU.policy_preset,
    )
    assert p.device == "cuda" and p.batch_size > CPU.batch_size
    assert p.eval_episodes >= 50 and p.eval_batch_size > 1 and p.eval_async_envs
    assert p.steps % p.curve_points == 0
    runs = p.runs()
    assert {r.contender for r in runs} == {"act", "focal_cvae"}
    assert all(r.eval_scenes == p.eval_scenes and r.train_scene == "normal" for r in runs)


def test_the_window_records_no_shifted_held_out_set_and_scores_offline_on_its_gpu(tmp_path, monkeypatch):
    assert CPU.shifted_heldout_every is not None  # what it would otherwise inherit
    bench = Benchmark(GPU_WINDOW, GPU_WINDOW.runs(), tmp_path)
    recordings = [s.name for s in bench.plan() if s.name.startswith("record")]
    assert recordings == ["record/transfer_cube/normal", "record-heldout/transfer_cube/normal"]
    offline = offline_stages(bench, tmp_path / "offline.json", tmp_path / "shift.json")
    assert [s.name for s in offline] == ["offline/act/transfer_cube", "offline/focal_cvae/transfer_cube"]
    # No GPU here: the scoring itself is replaced, to see where the stage asks it to run.
    devices = []
    monkeypatch.setattr(
        stages, "offline_curve", lambda *a, **kw: devices.append(kw["device"]) or {"steps": []}
    )
    offline[1].run(tmp_path / "offline.log")
    assert devices == ["cuda"]


def test_the_bench_finds_the_commands_of_a_site_on_path(tmp_path, monkeypatch):
    """A wheel set installed with `pip install --target` has its scripts in its own bin folder, not beside
    the interpreter: the bench takes them from PATH then."""
    monkeypatch.setattr(runner, "BIN", tmp_path / "interpreter-bin")
    site_bin = tmp_path / "site" / "carry-1" / "bin"
    site_bin.mkdir(parents=True)
    (site_bin / "lerobot-train").write_text("#!/bin/sh\n")
    (site_bin / "lerobot-train").chmod(0o755)
    monkeypatch.setenv("PATH", f"{site_bin}:/usr/bin:/bin")
    assert runner.console_script("lerobot-train") == str(site_bin / "lerobot-train")
    with pytest.raises(StageError, match="No `lerobot-eval` beside .* nor on PATH"):
        runner.console_script("lerobot-eval")


def test_async_eval_default_is_lerobots_so_other_presets_evaluate_as_before():
    # Every preset now passes --eval.use_async_envs; its default is LeRobot's own.
    default = BenchPreset.__dataclass_fields__["eval_async_envs"].default
    assert default == EvalConfig.__dataclass_fields__["use_async_envs"].default
    assert all(get_preset(n).eval_async_envs == default for n in ("smoke", "cpu", "gpu"))
    assert study_preset("cpu_pilot").eval_async_envs == default


@pytest.mark.usefixtures("demos_without_files")
def test_both_contenders_get_the_same_budget_and_async_batched_evaluation(tmp_path, monkeypatch):
    bench = Benchmark(GPU_WINDOW, GPU_WINDOW.runs(), tmp_path)
    stages = {s.name: s for s in bench.plan()}
    commands: dict[str, list[str]] = {}
    monkeypatch.setattr(runner, "run_logged", lambda cmd, log: commands.setdefault(log.stem, cmd))
    for name, stage in stages.items():
        if name.startswith(("train/", "eval/")):
            with pytest.raises(StageError):  # nothing was trained or evaluated: the stage says so
                stage.run(bench.log(name))

    act, focal = commands["train_act_transfer_cube"], commands["train_focal_cvae_transfer_cube"]
    shared = ("--steps", "--batch_size", "--num_workers", "--save_freq", "--seed")
    shared += tuple(f"--policy.{f}" for f in ("device", "dim_model", "n_heads", "chunk_size", "optimizer_lr"))
    assert {f: _value(act, f) for f in shared} == {f: _value(focal, f) for f in shared}
    assert (_value(act, "--steps"), _value(act, "--batch_size"), _value(act, "--policy.device")) == (
        str(GPU_WINDOW.steps),
        str(GPU_WINDOW.batch_size),
        "cuda",
    )
    # The same demonstrations: focal_cvae reads the RGB-D recording, ACT its RGB-only view.
    recording = bench.recording("transfer_cube", "normal")
    assert _value(focal, "--dataset.root") == str(recording)
    assert _value(act, "--dataset.root") == str(view_root(recording, "rgb"))

    evals = [cmd for log, cmd in commands.items() if log.startswith("eval_")]
    assert len(evals) == 4  # 2 contenders x (normal, background_color)
    flags = ("--eval.n_episodes", "--eval.batch_size", "--eval.use_async_envs", "--policy.device")
    for cmd in evals:
        assert [_value(cmd, f) for f in flags] == ["50", "10", "true", "cuda"]
    # LeRobot 0.6's EvalConfig takes these flags as they are written.
    parsed = draccus.parse(EvalConfig, args=[a.replace("--eval.", "--") for a in evals[0] if "--eval." in a])
    assert (parsed.n_episodes, parsed.batch_size, parsed.use_async_envs) == (50, 10, True)


STUB = """#!{python}
# Stand-in for lerobot-focal-bench: logs its arguments, wall-clock span, PYTHONPATH and PATH; fails for the
# contender $STUB_FAIL in the eval phase. A "stage" of $STUB_TICKS ticks of 0.25 s resumes where a
# killed call left it: its progress is kept per --only selection in the work dir.
import json, os, sys, time
start = time.time()
args = sys.argv[1:]
only = args[args.index("--only") + 1] if "--only" in args else "report"
progress = os.path.join(args[args.index("--work-dir") + 1], "progress-" + only.replace("/", "_") + ".txt")
os.makedirs(os.path.dirname(progress), exist_ok=True)
needed = int(os.environ.get("STUB_TICKS", "4"))
def ticks():
    return len(open(progress).read()) if os.path.exists(progress) else 0
while ticks() < needed:
    time.sleep(0.25)
    with open(progress, "a") as out:
        out.write(".")
with open(os.environ["STUB_CALLS"], "a") as out:
    record = {{"args": args, "start": start, "end": time.time(), "pid": os.getpid()}}
    record.update(pythonpath=os.environ.get("PYTHONPATH", ""), path=os.environ["PATH"], sys_path=sys.path)
    out.write(json.dumps(record) + "\\n")
fail = os.environ.get("STUB_FAIL")
sys.exit(1 if fail and only == "*/" + fail + "[/@]*" else 0)
"""


def _run_script(
    args: list[str], site: Path | None = None, timeout: float = 300, **env: str
) -> subprocess.CompletedProcess:
    """The window script, with this interpreter's environment first on PATH and, with `site`, that folder
    (made here if need be) as its site, so it never sources scripts/setup.sh, which makes a virtualenv."""
    path = f"{Path(sys.executable).parent}:{os.environ['PATH']}"
    if site is not None:
        site.mkdir(parents=True, exist_ok=True)
    isolated = [] if site is None else ["--site", str(site), "--wheels", str(site.parent / "no-wheels")]
    return subprocess.run(
        ["bash", str(SCRIPT), *args, *isolated],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PATH": path, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **env},
    )


def _stub(tmp_path: Path) -> tuple[Path, Path]:
    stub, calls = tmp_path / "bench", tmp_path / "calls.jsonl"
    stub.write_text(STUB.format(python=sys.executable))
    stub.chmod(0o755)
    return stub, calls


def _calls(calls: Path) -> list[dict]:
    return sorted((json.loads(line) for line in calls.read_text().splitlines()), key=lambda c: c["start"])


def _only(call: dict) -> str:
    return call["args"][call["args"].index("--only") + 1] if "--only" in call["args"] else ""


SMOKE = ["--preset", "smoke", "--contenders", "act", "focal_cvae", "--scenes", "normal"]


def test_script_runs_data_then_contenders_side_by_side_then_the_report(tmp_path):
    stub, calls = _stub(tmp_path)
    work, out, returned = tmp_path / "work", tmp_path / "out", tmp_path / "returned"
    args = [*SMOKE, "--work-dir", str(work), "--output", str(out), "--results-to", str(returned)]
    proc = _run_script(
        args, tmp_path / "site", LEROBOT_FOCAL_BENCH=str(stub), STUB_CALLS=str(calls), STUB_FAIL="focal_cvae"
    )
    assert proc.returncode == 1, proc.stderr  # focal_cvae's evaluation failed; the report was still written
    assert f"see {work}/logs/gpu_window_eval_focal_cvae.log" in proc.stderr
    # What the call hands back: the finished phases (not the failed one) and the end of each phase's log.
    assert [line.split()[0] for line in (returned / "gpu_window_phases.txt").read_text().splitlines()] == [
        "data",
        "train",
        "report",
    ]
    assert f"==> {work}/logs/gpu_window_eval_focal_cvae.log" in (returned / "gpu_window_logs.txt").read_text()

    data, *per_contender, report = _calls(calls)
    common = ["--preset", "smoke", "--work-dir", str(work), "--scenes", "normal"]
    assert data["args"][: len(common)] == common and data["args"][-4:] == [
        "--only",
        "[rv]*",
        "--output",
        f"{work}/phase-reports/data",
    ]
    assert "act focal_cvae" in " ".join(data["args"])
    by_phase = {
        (_only(c).split("/")[0], c["args"][c["args"].index("--contenders") + 1]): c for c in per_contender
    }
    assert set(by_phase) == {(p, c) for p in ("train", "*") for c in ("act", "focal_cvae")}
    for (kind, name), call in by_phase.items():
        assert _only(call) == f"{kind}/{name}[/@]*"
        assert call["start"] >= data["end"]  # after the data...
        assert report["start"] >= call["end"]  # ...and before the measurements and the report
    for kind in ("train", "*"):  # each phase's contenders side by side
        act, focal = by_phase[kind, "act"], by_phase[kind, "focal_cvae"]
        assert act["start"] < focal["end"] and focal["start"] < act["end"]
    # Every evaluation after every training.
    assert min(by_phase["*", c]["start"] for c in ("act", "focal_cvae")) >= max(
        by_phase["train", c]["end"] for c in ("act", "focal_cvae")
    )
    assert report["args"][-4:] == ["--only", "measure/*", "--output", str(out)]
    for line in ("data (", "train (side by side) in", "eval (side by side) in", "measurements and report in"):
        assert f"gpu_window: {line}" in proc.stdout
    for phase in ("data", "train", "eval", "report"):  # each announced with its estimate
        assert re.search(rf"gpu_window: phase {phase}: estimated \d+ s of device time", proc.stdout)


def test_the_site_goes_on_the_paths_after_the_trees_code_without_setup_sh(tmp_path):
    stub, calls = _stub(tmp_path)
    site = tmp_path / "site"
    for carry in ("carry-1", "carry-2"):
        (site / carry / "bin").mkdir(parents=True)
    (site / "installed.txt").write_text("set carry-1\nset carry-2\n")
    work = tmp_path / "work"
    proc = _run_script(
        [*SMOKE, "--phase", "data", "--work-dir", str(work)],
        site,
        LEROBOT_FOCAL_BENCH=str(stub),
        STUB_CALLS=str(calls),
        PYTHONPATH="/the/callers",
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (call,) = _calls(calls)
    assert call["pythonpath"].split(":") == [
        str(ROOT / "src"),
        str(site / "carry-1"),
        str(site / "carry-2"),
        "/the/callers",
    ]
    # The site's script folders before the PATH the script was given (_run_script's), and nothing else:
    # scripts/setup.sh, which puts the repository's .venv/bin first, was not sourced.
    given = f"{Path(sys.executable).parent}:{os.environ['PATH']}"
    assert call["path"].split(":") == [str(site / "carry-2" / "bin"), str(site / "carry-1" / "bin")] + (
        given.split(":")
    )
    assert str(site / "carry-1") in call["sys_path"]


def test_a_phase_past_the_limit_stops_with_call_again_and_the_next_call_resumes_it(tmp_path):
    stub, calls = _stub(tmp_path)
    work = tmp_path / "work"
    args = [*SMOKE, "--phase", "data", "--work-dir", str(work)]
    # 15 s of work; the call's limit counts from its start, the project's import (seconds) included.
    env = {"LEROBOT_FOCAL_BENCH": str(stub), "STUB_CALLS": str(calls), "STUB_TICKS": "60"}
    begin = time.time()
    first = _run_script([*args, "--phase-limit", "15"], tmp_path / "site", **env)
    assert first.returncode == 3, first.stdout + first.stderr
    assert time.time() - begin < 15 + 30 and "stopped at --phase-limit 15 s" in first.stdout
    assert not calls.exists()  # the stand-in was stopped before it finished
    progress = work / "progress-[rv]*.txt"
    done_first = len(progress.read_text())
    assert 0 < done_first < 60
    time.sleep(1.0)
    assert len(progress.read_text()) == done_first  # nothing of it runs on
    second = _run_script([*args, "--phase-limit", "120"], tmp_path / "site", **env)
    assert second.returncode == 0, second.stdout + second.stderr
    assert len(progress.read_text()) == 60  # resumed, not started again
    (call,) = _calls(calls)
    assert call["end"] - call["start"] < 0.25 * (60 - done_first) + 5.0


def test_phase_all_starts_a_phase_only_where_its_estimate_fits_and_later_calls_go_on(tmp_path):
    """The smoke preset's estimates for one seed (data 68 s, train 35 s, eval 68 s, report 110 s) against a
    100 s call:
    the first call runs data, train and eval (the stand-in takes a second each), then leaves the report,
    whose estimate no longer fits, to the second call, which starts no finished phase again."""
    stub, calls = _stub(tmp_path)
    work = tmp_path / "work"
    args = [*SMOKE, "--seeds", "1000", "--work-dir", str(work), "--phase-limit", "100"]
    env = {"LEROBOT_FOCAL_BENCH": str(stub), "STUB_CALLS": str(calls)}
    first = _run_script(args, tmp_path / "site", **env)
    assert first.returncode == 3 and "phase report does not fit" in first.stdout, first.stdout + first.stderr
    second = _run_script(args, tmp_path / "site", **env)
    assert second.returncode == 0, second.stdout + second.stderr
    for name in ("data", "train", "eval"):
        assert f"gpu_window: phase {name} finished in an earlier call" in second.stdout
    phases = [_only(c).split("/")[0] for c in _calls(calls)]
    assert phases == ["[rv]*", "train", "train", "*", "*", "measure"]


def test_dry_run_prints_every_phase_with_its_estimate_and_a_total_within_the_window(tmp_path):
    proc = _run_script(["--dry-run", "--work-dir", str(tmp_path / "w")], tmp_path / "site")
    assert proc.returncode == 0, proc.stderr
    for phase in ("install", "data", "train", "eval", "report"):
        assert re.search(rf"^  {phase} +\d+ s  ", proc.stdout, re.M), proc.stdout
    total = int(re.search(r"total: (\d+) s", proc.stdout).group(1))
    assert total <= 15 * 60 and "within the 900 s" in proc.stdout
    assert "is an assumption" in proc.stdout and "gpu_window_rates.toml" in proc.stdout
    calls = re.findall(r"call \d+: (.*) \((\d+) s\)", proc.stdout)
    assert calls and all(int(seconds) <= 480 for _, seconds in calls)
    assert not (tmp_path / "w").exists()  # nothing ran


def test_the_plan_packs_phases_into_calls_under_the_limit():
    plan = _plan()
    phases = [
        plan.Estimate(name, seconds, "") for name, seconds in (("data", 100), ("train", 700), ("eval", 50))
    ]
    calls = plan.calls(phases, [10.0, 10.0, 25.0], 300)
    assert [[p for p, _ in call] for call in calls] == [
        ["install"],
        ["install"],
        ["install", "data"],
        ["train"],
        ["train"],
        ["train", "eval"],
    ]
    assert all(sum(s for _, s in call) <= 300 for call in calls)
    assert sum(s for call in calls for p, s in call if p == "train") == 700


def test_script_refuses_unknown_arguments_before_any_work(tmp_path):
    proc = _run_script(["--work-dir", str(tmp_path / "w"), "--steps", "3"])
    assert proc.returncode == 2 and "unknown argument '--steps'" in proc.stderr
    assert not (tmp_path / "w").exists()
    proc = _run_script(["--phase", "warmup"])
    assert (
        proc.returncode == 2
        and "--phase must be one of install, data, train, eval, report, all" in proc.stderr
    )


@pytest.mark.skipif(torch.cuda.is_available(), reason="with a GPU this would run the whole window")
def test_script_refuses_the_gpu_preset_without_a_gpu(tmp_path):
    proc = _run_script(["--work-dir", str(tmp_path / "w")], tmp_path / "site")
    assert proc.returncode == 2 and "torch sees no GPU" in proc.stderr and "--preset smoke" in proc.stderr
    assert not (tmp_path / "w").exists()


@pytest.mark.slow
@pytest.mark.heavy
def test_script_end_to_end_on_the_cpu_with_tiny_sizes(tmp_path):
    """The real script and CLIs with the smoke preset's sizes: one contender, one scene, one seed, every
    phase in one call; then the training phase again, which trains nothing. (Two contenders side by side
    are the stand-in's tests above: the real CLIs add nothing to that but minutes.)"""
    work, out, returned = tmp_path / "work", tmp_path / "out", tmp_path / "returned"
    args = ["--preset", "smoke", "--contenders", "focal_cvae", "--scenes", "normal", "--seeds", "1000"]
    args += ["--work-dir", str(work), "--output", str(out), "--phase-limit", "1800"]
    proc = _run_script([*args, "--results-to", str(returned)], tmp_path / "site", timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    assert {(r["policy"], r["scene"]) for r in results["phase_success"]} == {("focal_cvae", "normal")}
    assert set(results["offline"]["AlohaTransferCube-v0"]) == {"focal_cvae"}
    assert set(results["measurements"]["cost"]) == {"focal_cvae"}
    assert all(s["status"] == "done" for s in results["status"].values())
    assert (work / "logs" / "gpu_window_train_focal_cvae.log").exists() and "gpu_window: total" in proc.stdout
    assert json.loads((returned / "results.json").read_text()) == results
    assert json.loads((returned / "status.json").read_text()).keys() == results["status"].keys()

    # Started again, nothing is trained again.
    train_log = work / "logs" / "train_focal_cvae_transfer_cube.log"
    size = train_log.stat().st_size
    again = _run_script([*args, "--phase", "train"], tmp_path / "site", timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert train_log.stat().st_size == size
