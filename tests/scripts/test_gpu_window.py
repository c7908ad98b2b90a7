"""The gpu_window preset and `scripts/gpu_window.sh`: one 15-minute GPU window, contenders side by side."""

import json
import os
import subprocess
import sys
from pathlib import Path

import draccus
import pytest
import torch
from lerobot.configs.default import EvalConfig

from lerobot_focal.bench import runner
from lerobot_focal.bench.datasets import view_root
from lerobot_focal.bench.presets import CPU, GPU, GPU_WINDOW, BenchPreset, get_preset
from lerobot_focal.bench.runner import Benchmark, StageError

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "gpu_window.sh"


def _value(cmd: list[str], flag: str) -> str:
    """The value of `--flag=value` in a command line."""
    (value,) = [a.split("=", 1)[1] for a in cmd if a.startswith(f"{flag}=")]
    return value


def test_gpu_window_preset_is_act_vs_focal_cvae_at_the_cpu_sizes():
    p = get_preset("gpu_window")
    assert p is GPU_WINDOW and GPU.name == "gpu"  # the full gpu preset stays
    assert p.tasks == ("transfer_cube",) and set(p.contenders) == {"act", "focal_cvae"}
    assert p.eval_scenes == ("normal", "background_color") and p.extra_train_scenes == {}
    # The cpu preset's data and widths, so the two presets' rows compare.
    assert (p.num_demos, p.height, p.width, p.size) == (CPU.num_demos, CPU.height, CPU.width, CPU.size)
    assert p.device == "cuda" and p.batch_size > CPU.batch_size
    assert p.eval_episodes >= 50 and p.eval_batch_size > 1 and p.eval_async_envs
    assert p.steps % p.curve_points == 0
    runs = p.runs()
    assert {r.contender for r in runs} == {"act", "focal_cvae"}
    assert all(r.eval_scenes == p.eval_scenes and r.train_scene == "normal" for r in runs)


def test_async_eval_default_is_lerobots_so_other_presets_evaluate_as_before():
    # Every preset now passes --eval.use_async_envs; its default is LeRobot's own.
    default = BenchPreset.__dataclass_fields__["eval_async_envs"].default
    assert default == EvalConfig.__dataclass_fields__["use_async_envs"].default
    assert all(get_preset(n).eval_async_envs == default for n in ("smoke", "cpu", "cpu_pilot", "gpu"))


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
# Stand-in for lerobot-focal-bench: logs its arguments and wall-clock span; fails for $STUB_FAIL.
import json, os, sys, time
start = time.time()
time.sleep(1.0)
with open(os.environ["STUB_CALLS"], "a") as out:
    out.write(json.dumps({{"args": sys.argv[1:], "start": start, "end": time.time()}}) + "\\n")
fail = os.environ.get("STUB_FAIL")
sys.exit(1 if fail and f"*/{{fail}}[/@]*" in sys.argv else 0)
"""


def _run_script(args: list[str], **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(SCRIPT), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **env},
    )


def test_script_runs_data_then_contenders_side_by_side_then_the_report(tmp_path):
    stub, calls = tmp_path / "bench", tmp_path / "calls.jsonl"
    stub.write_text(STUB.format(python=sys.executable))
    stub.chmod(0o755)
    work, out = tmp_path / "work", tmp_path / "out"
    args = ["--preset", "smoke", "--work-dir", str(work), "--output", str(out)]
    args += ["--contenders", "act", "focal_cvae", "--scenes", "normal"]
    proc = _run_script(args, LEROBOT_FOCAL_BENCH=str(stub), STUB_CALLS=str(calls), STUB_FAIL="focal_cvae")
    assert proc.returncode == 1, proc.stderr  # focal_cvae's pipeline failed; the report was still written
    assert f"see {work}/logs/gpu_window_focal_cvae.log" in proc.stderr

    logged = [json.loads(line) for line in calls.read_text().splitlines()]
    data, *pipelines, report = sorted(logged, key=lambda call: call["start"])
    common = ["--preset", "smoke", "--work-dir", str(work), "--scenes", "normal"]
    assert data["args"][: len(common)] == common and data["args"][-4:] == [
        "--only",
        "[rv]*",
        "--output",
        f"{work}/phase-reports/data",
    ]
    assert "act focal_cvae" in " ".join(data["args"])
    by_contender = {c["args"][c["args"].index("--contenders") + 1]: c for c in pipelines}
    assert set(by_contender) == {"act", "focal_cvae"}
    for name, call in by_contender.items():
        assert call["args"][call["args"].index("--only") + 1] == f"*/{name}[/@]*"
        assert call["start"] >= data["end"]  # after the data...
        assert report["start"] >= call["end"]  # ...and before the measurements and the report
    act, focal = by_contender["act"], by_contender["focal_cvae"]
    assert act["start"] < focal["end"] and focal["start"] < act["end"]  # side by side
    assert report["args"][-4:] == ["--only", "measure/*", "--output", str(out)]
    for phase in ("data (", "pipelines (", "measurements and report in", "total"):
        assert f"gpu_window: {phase}" in proc.stdout


def test_script_refuses_unknown_arguments_before_any_work(tmp_path):
    proc = _run_script(["--work-dir", str(tmp_path / "w"), "--steps", "3"])
    assert proc.returncode == 2 and "unknown argument '--steps'" in proc.stderr
    assert not (tmp_path / "w").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="with a GPU this would run the whole window")
def test_script_refuses_the_gpu_preset_without_a_gpu(tmp_path):
    proc = _run_script(["--work-dir", str(tmp_path / "w")])
    assert proc.returncode == 2 and "torch sees no GPU" in proc.stderr and "--preset smoke" in proc.stderr
    assert not (tmp_path / "w").exists()


@pytest.mark.slow
def test_script_end_to_end_on_the_cpu_with_tiny_sizes(tmp_path):
    """The real script and CLIs with the smoke preset's sizes: two contenders side by side, one scene, one
    seed."""
    work, out = tmp_path / "work", tmp_path / "out"
    args = ["--preset", "smoke", "--contenders", "act", "focal_cvae", "--scenes", "normal", "--seeds", "1000"]
    args += ["--work-dir", str(work), "--output", str(out)]
    proc = _run_script(args)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    assert {(r["policy"], r["scene"]) for r in results["phase_success"]} == {
        ("act", "normal"),
        ("focal_cvae", "normal"),
    }
    assert set(results["offline"]["AlohaTransferCube-v0"]) == {"act", "focal_cvae"}
    assert set(results["measurements"]["cost"]) == {"act", "focal_cvae"}
    assert all(s["status"] == "done" for s in results["status"].values())
    assert (work / "logs" / "gpu_window_act.log").exists() and "gpu_window: total" in proc.stdout

    # Started again, nothing is trained again.
    train_log = work / "logs" / "train_focal_cvae_transfer_cube.log"
    size = train_log.stat().st_size
    again = _run_script(args)
    assert again.returncode == 0, again.stderr[-3000:]
    assert train_log.stat().st_size == size
