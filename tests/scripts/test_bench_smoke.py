"""`lerobot-focal-bench --preset smoke` end to end through the real CLIs: killed with SIGKILL while
recording, training and evaluating and restarted each time with the same command, it finishes every stage
once; started again it redoes nothing; the stages that were killed give what an uninterrupted run gives."""

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_focal.bench.run.forkserver import ENV_FLAG as FORK_SERVER_FLAG
from lerobot_focal.constants import TRANSFER_CUBE

BIN = Path(sys.executable).parent

pytestmark = pytest.mark.heavy


def smoke_cmd(work: Path, out: Path) -> list[str]:
    return [
        str(BIN / "lerobot-focal-bench"),
        "--preset",
        "smoke",
        "--work-dir",
        str(work),
        "--output",
        str(out),
    ]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> tuple[Path, Path, list[str], str]:
    """One smoke benchmark, killed (the bench and every child: recorder, lerobot-train, lerobot-eval) at
    each of `KILL_POINTS`: mid-recording, mid-evaluation (focal_cvae's second seed) and mid-training (ACT +
    depth, the reference, after both rivals' seeds have finished) once its first checkpoint is saved; each
    time restarted with the same command, the last time to the end. Returns (work dir, output dir,
    command, the stderr of all four processes)."""
    root = tmp_path_factory.mktemp("smoke")
    work, out = root / "work", root / "out"
    cmd = smoke_cmd(work, out)
    # A user's shell: tests that import `lerobot-focal-record-sim`'s module set its variables in this process.
    env = {k: v for k, v in os.environ.items() if k not in ("SVT_LOG", "HF_DATASETS_DISABLE_PROGRESS_BARS")}
    logs = work / "logs"
    stderrs = []
    for marker in KILL_POINTS:
        stderr_file = root / f"stderr-{marker}.txt"
        with stderr_file.open("w") as stderr:
            proc = subprocess.Popen(
                cmd, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True, env=env
            )
            deadline = time.time() + 900
            log = logs / f"{marker}.log"
            while not KILL_POINTS[marker](work, log):
                assert proc.poll() is None, f"the bench ended before the kill point of {marker}"
                assert time.time() < deadline, f"no kill point of {marker} after 900 s"
                time.sleep(0.01)
            if marker.startswith(("record_", "eval_")):
                time.sleep(1.0)  # let the stage's command get going
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        assert proc.returncode == -signal.SIGKILL
        if marker.startswith("train_"):  # killed between its checkpoints, not before or after them
            checkpoints = work / "train" / KILLED_TRAINING / "checkpoints"
            assert _step(checkpoints / "last") == 2 and not (checkpoints / "000004").exists()
        stderrs.append(stderr_file.read_text())
        status = json.loads((work / "status.json").read_text()) if (work / "status.json").exists() else {}
        assert marker not in {k.replace("/", "_") for k, v in status.items() if v["status"] == "done"}
        if marker.startswith("train_"):  # a run cut mid-training has its record, for a report meanwhile
            record = json.loads((work / "train" / TRAINING_RECORD).read_text())
            assert record["preset"] == "smoke" and record["demo_fingerprint"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1500, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return work, out, cmd, "\n".join([*stderrs, proc.stderr])


# Where the run killed mid-training keeps its provenance record until it finishes.
TRAINING_RECORD = "act_depth_trainable_norm/AlohaTransferCube-v0.training-provenance.json"

# The training the fixture kills after its first checkpoint (step 2 of 4), and resumes.
KILLED_TRAINING = "act_depth_trainable_norm/AlohaTransferCube-v0"


def _step(checkpoint: Path) -> int | None:
    """The step in a checkpoint's training state, None before that state is complete."""
    state = checkpoint / "training_state" / "training_step.json"
    return json.loads(state.read_text())["step"] if state.exists() else None


def _log_started(work: Path, log: Path) -> bool:
    return log.exists() and log.stat().st_size > 0


def _first_checkpoint_saved(work: Path, log: Path) -> bool:
    # LeRobot points `last` at a checkpoint once its training state is written.
    return _step(work / "train" / KILLED_TRAINING / "checkpoints" / "last") is not None


# The stages the fixture kills, by their log's name, and when: once the stage's log has content (its
# command has started; then one more second), or, for the training, once it has saved a checkpoint.
KILL_POINTS = {
    "record_transfer_cube_normal": _log_started,
    "eval_focal_cvae~seed2000_transfer_cube_normal": _log_started,
    "train_act_depth_trainable_norm_transfer_cube": _first_checkpoint_saved,
}


def _bench_in_process(cmd: list[str], capsys) -> tuple[int, str]:
    """`lerobot-focal-bench` with the arguments of `cmd`, called in this process: its exit code and what
    it wrote to stderr."""
    from lerobot_focal.cli.bench import main

    capsys.readouterr()
    code = main(cmd[1:])
    return code, capsys.readouterr().err


@pytest.mark.slow
def test_smoke_benchmark_end_to_end_and_resume(smoke_run, capsys):
    work, out, cmd, _ = smoke_run
    results = json.loads((out / "results.json").read_text())
    # The two rivals with two seeds each; ACT + depth, a reference, with the first seed in both scenes.
    rivals = ("focal_cvae", "act_trainable_norm")
    contenders = (*rivals, "act_depth_trainable_norm")
    normal_runs = [f"{c}{seed}" for c in rivals for seed in ("", "~seed2000")] + ["act_depth_trainable_norm"]
    colour_runs = ["act_depth_trainable_norm@background_color"]
    rows = {(r["policy"], r["scene"]): r for r in results["phase_success"]}
    assert set(rows) == {(label, s) for label in normal_runs for s in ("normal", "background_color")} | {
        (label, "background_color") for label in colour_runs
    }
    # A primary cell pools the run's 2 checkpoints (1 episode each); a secondary cell has the budget's alone.
    for (label, scene), row in rows.items():
        touched = row["tasks"]["AlohaTransferCube-v0"]["touched"]
        primary = scene == ("normal" if "@" not in label else "background_color")
        assert touched["episodes"] == (2 if primary else 1), (label, scene)
        assert 0 <= touched["ci_low"] <= touched["percent"] <= touched["ci_high"]
    # Protocol v2: each cell over its seeds (the reference's: one), the pre-registered comparison tested.
    protocol = results["protocol"]["AlohaTransferCube-v0"]
    cells = {(c["contender"], c["train_scene"], c["scene"]): c for c in protocol["cells"]}
    assert set(cells) == {(c, "normal", s) for c in contenders for s in ("normal", "background_color")} | {
        ("act_depth_trainable_norm", "background_color", "background_color")
    }
    transferred = cells[("focal_cvae", "normal", "normal")]["phases"]["transferred"]
    assert transferred["seeds"] == [1000, 2000] and transferred["episodes_per_seed"] == [2, 2]
    reference = cells[("act_depth_trainable_norm", "background_color", "background_color")]
    assert reference["reference"] and reference["phases"]["transferred"]["seeds"] == [1000]
    (comparison,) = protocol["comparisons"]
    assert (comparison["rival"], comparison["status"], comparison["seeds"]) == (
        "act_trainable_norm",
        "tested",
        [1000, 2000],
    )
    # 2 episodes per seed: too few for the seed-level test, so no verdict (the episode-level CMH still runs).
    assert (
        comparison["p"] is None and comparison["holm_p"] is None and "episode(s)" in comparison["untestable"]
    )
    assert comparison["verdict"] == "the data cannot tell" and 0 < comparison["p_cmh"] <= 1
    # The robustness curve: every normal-trained contender in background_color at severity 0, 0.5 and 1.
    curves = {(c["contender"], c["scene"]): c for c in protocol["robustness"]}
    assert set(curves) == {(c, "background_color") for c in contenders}
    for (contender, _), curve in curves.items():
        assert [p["severity"] for p in curve["points"]] == [0.0, 0.5, 1.0]
        per_seed = [1] if contender == "act_depth_trainable_norm" else [1, 1]
        assert all(p["phases"]["touched"]["episodes_per_seed"] == per_seed for p in curve["points"])
    # Every trained run records where it comes from; all trained on one recording under one preset.
    provenance = results["provenance"]
    assert set(provenance) == {f"{label}/transfer_cube" for label in normal_runs + colour_runs}
    per_scene = []
    for trained_in_colour in (False, True):  # one recording per training scene, RGB and depth views alike
        fingerprints = {
            p["demo_fingerprint"] for k, p in provenance.items() if ("@" in k) == trained_in_colour
        }
        assert len(fingerprints) == 1
        per_scene.append(fingerprints.pop())
    # The two scenes' recordings share their trajectories but not their pixels.
    assert per_scene[0] != per_scene[1]
    assert len({p["trajectory_fingerprint"] for p in provenance.values()}) == 1
    assert (
        len({p["preset_hash"] for p in provenance.values()}) == 1 and results["provenance_differences"] == []
    )
    assert all(p["versions"]["lerobot"] and p["commit"] for p in provenance.values())
    assert not list((work / "train").glob("*/*.training-provenance.json"))  # all moved into their runs
    cost = results["measurements"]["cost"]
    assert set(cost) == set(contenders)
    assert cost["act_depth_trainable_norm"]["gflops"] > cost["act_trainable_norm"]["gflops"]  # a depth ResNet
    assert all(c["params_m"] > 0 and c["latency_ms"] > 0 and c["train_step_s"] > 0 for c in cost.values())
    episodes = {e["scene"]: e for e in results["measurements"]["attention"]}
    assert set(episodes) == {"normal", "background_color"}
    for episode in episodes.values():
        assert len(episode["depth_share"]) == len(episode["reward"]) > 0
        assert all(0 < share < 1 for share in episode["depth_share"])
    # Held-out action error at every saved checkpoint (steps 4 // curve_points 2 = 2 and 4).
    offline = results["offline"][TRANSFER_CUBE]  # results.json keys it by task
    assert set(offline) == set(normal_runs) | set(colour_runs)
    for label, curve in offline.items():
        assert curve["steps"] == [2, 4]
        assert len(curve["action_l1"]) == 2 and all(math.isfinite(v) and v > 0 for v in curve["action_l1"])
        blanked = curve["action_l1_depth_blanked"]
        if label.startswith("act_trainable_norm"):  # RGB only: nothing to blank
            assert blanked == [None, None]
        else:
            assert len(blanked) == 2 and all(math.isfinite(v) and v > 0 for v in blanked)
        no_rgb = curve["action_l1_rgb_blanked"]  # every contender reads colour
        assert len(no_rgb) == 2 and all(math.isfinite(v) and v > 0 for v in no_rgb)
    assert (work / "datasets" / "aloha_transfer_cube_normal_heldout1ep_48x64" / "meta" / "info.json").exists()
    # The held-out demos re-recorded in the other evaluation scene: the same actions and depth (same seed,
    # only the light differs), other colours; every run scored on them at step 4 (shifted_heldout_every).
    normal, dark = (
        LeRobotDataset("local/h", root=work / "datasets" / f"aloha_transfer_cube_{scene}_heldout1ep_48x64")
        for scene in ("normal", "background_color")
    )
    assert torch.equal(torch.stack(normal.hf_dataset["action"][:]), torch.stack(dark.hf_dataset["action"][:]))
    frame = len(normal) // 2
    assert torch.equal(
        normal[frame]["observation.images.top_depth"], dark[frame]["observation.images.top_depth"]
    )
    assert not torch.equal(normal[frame]["observation.images.top"], dark[frame]["observation.images.top"])
    shifted = results["offline_shift"][TRANSFER_CUBE]
    assert set(shifted) == set(normal_runs)  # a run trained in background_color is evaluated there only
    for by_scene in shifted.values():
        assert set(by_scene) == {"background_color"}
        assert by_scene["background_color"]["steps"] == [4]
        assert all(math.isfinite(v) and v > 0 for v in by_scene["background_color"]["action_l1"])
    assert shifted["focal_cvae"]["background_color"]["action_l1"] != offline["focal_cvae"]["action_l1"][-1:]
    markdown = (out / "results.md").read_text()
    assert "Phase success per run and scene" in markdown and "Efficiency (paper Table 7)" in markdown
    assert "| Table 2, cube: `focal_cvae` vs `act_trainable_norm` | transferred | 94 / 86 |" in markdown
    assert (out / "protocol_AlohaTransferCube-v0.png").stat().st_size > 0
    assert (out / "severity_AlohaTransferCube-v0.png").stat().st_size > 0
    assert "Held-out action error" in markdown and "| focal_cvae | " in markdown
    assert "| run | step | training scene | background_color |" in markdown
    assert (out / "phase_success.png").stat().st_size > 0 and (out / "attention_share.png").stat().st_size > 0
    assert (out / "learning_curves.png").stat().st_size > 0
    # act_trainable_norm's rollout curve at both checkpoints, the budget read from it, and focal_cvae's Fisher cells.
    curve = results["rollout_curve"]["AlohaTransferCube-v0"]
    assert [p["step"] for p in curve] == [2, 4] and all(p["rates"]["touched"]["episodes"] == 1 for p in curve)
    assert results["budget"] == 4  # declared by the preset
    assert results["curve_target_step"]["AlohaTransferCube-v0"]["step"] in (2, 4)  # a diagnostic
    # focal_cvae's curve at the same steps (both up to the smoke budget of 4), the same episodes.
    focal_curve = results["rollout_curve_compared"]["focal_cvae"]["AlohaTransferCube-v0"]
    assert [p["step"] for p in focal_curve] == [2, 4]
    assert all(p["rates"]["touched"]["episodes"] == 1 for p in focal_curve)
    assert "`focal_cvae` (Focal-CVAE (ours)) trained on the same demos" in markdown
    assert "Fisher p against `act_trainable_norm`:" in markdown
    assert results["rollout_curve_pooled"] == {}  # the curves are of the first seeds
    # Exploratory, per run: each focal_cvae run against the same-seed runs of its rivals, in each scene
    # (the one-seed reference has no second seed to meet).
    assert {(c["contender"], c["rival"], c["scene"]) for c in results["comparisons"]} == {
        (f"focal_cvae{seed}", f"{r}{seed}", s)
        for seed, rivals_of_seed in (
            ("", ("act_trainable_norm", "act_depth_trainable_norm")),
            ("~seed2000", ("act_trainable_norm",)),
        )
        for r in rivals_of_seed
        for s in ("normal", "background_color")
    }
    assert all(0 < v["p"] <= 1 for c in results["comparisons"] for v in c["phases"].values())
    assert (
        "The rollout curve (a diagnostic)" in markdown and "Per run, cell by cell (exploratory)" in markdown
    )
    assert (out / "rollout_curve.png").stat().st_size > 0
    assert all(s["status"] == "done" for s in results["status"].values())

    # Started again with the same arguments, nothing is redone.
    train_log = work / "logs" / "train_focal_cvae_transfer_cube.log"
    size = train_log.stat().st_size
    start = time.time()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-4000:]
    assert train_log.stat().st_size == size
    assert time.time() - start < 120

    # A report from what is finished, and a stage selection, run nothing either (the bench's `main` in
    # this process, which has imported LeRobot already; the run above is the CLI's).
    for extra in (["--report-only"], ["--only", "train/*"]):
        code, stderr = _bench_in_process([*cmd, *extra], capsys)
        assert code == 0, stderr[-4000:]
        assert train_log.stat().st_size == size
        assert json.loads((out / "results.json").read_text())["phase_success"] == results["phase_success"]

    # An offline stage alone, from the saved checkpoints: the same (deterministic) figures.
    scores = json.loads((work / "offline.json").read_text())
    del scores["transfer_cube"]["focal_cvae"]
    (work / "offline.json").write_text(json.dumps(scores))
    code, stderr = _bench_in_process([*cmd, "--only", "offline/focal_cvae/*"], capsys)
    assert "done: offline/focal_cvae/transfer_cube" in stderr, stderr[-2000:]
    assert code == 0, stderr[-4000:]
    assert train_log.stat().st_size == size
    assert json.loads((out / "results.json").read_text())["offline"][TRANSFER_CUBE] == offline


@pytest.mark.slow
def test_smoke_training_killed_after_its_first_checkpoint_resumed_from_it(smoke_run):
    """The training the fixture killed once its step-2 checkpoint was saved was started again with
    `--resume=true` from that checkpoint: it trained steps 3 and 4 only, where the data order had got to,
    and was not restarted from scratch."""
    work, *_ = smoke_run
    checkpoints = work / "train" / KILLED_TRAINING / "checkpoints"
    assert (_step(checkpoints / "000002"), _step(checkpoints / "000004"), _step(checkpoints / "last")) == (
        2,
        4,
        4,
    )
    assert not list(checkpoints.parents[1].glob("*.failed-*"))  # no attempt set aside and begun anew
    log = (work / "logs" / "train_act_depth_trainable_norm_transfer_cube.log").read_text()
    killed, resumed = log.split("\n$ ")[1:]  # the two lerobot-train commands
    assert "--resume=true" not in killed.splitlines()[0]
    assert "--resume=true" in resumed.splitlines()[0] and "--steps=4" in resumed.splitlines()[0]
    assert "Checkpoint policy after step 2" in killed and "Checkpoint policy after step 4" not in killed
    assert "Resuming data order at epoch" in resumed
    assert "Checkpoint policy after step 2" not in resumed and "Checkpoint policy after step 4" in resumed


@pytest.mark.slow
def test_smoke_report_figures_are_readable(smoke_run, tmp_path, monkeypatch):
    """Every figure of the smoke report, drawn again from its work dir, passes `layout_problems`."""
    from lerobot_focal.bench.report.render import plots
    from lerobot_focal.cli.bench import main

    work, *_ = smoke_run
    problems = {}
    save = plots._save_figure

    def check_then_save(fig, path):
        problems[path.name] = plots.layout_problems(fig)
        save(fig, path)

    monkeypatch.setattr(plots, "_save_figure", check_then_save)
    out = tmp_path / "report"
    assert main(["--preset", "smoke", "--work-dir", str(work), "--output", str(out), "--report-only"]) == 0
    assert {"phase_success.png", "protocol_AlohaTransferCube-v0.png", "learning_curves.png"} <= set(problems)
    assert {name: p for name, p in problems.items() if p} == {}


@pytest.mark.slow
def test_smoke_benchmark_console_is_quiet(smoke_run):
    """The README's main job prints our bars and stage lines, not a configuration dump of the SVT-AV1
    encoder per video written, per-episode `datasets` Map bars, or a torchcodec loading traceback."""
    _, out, _, stderr = smoke_run
    stages = json.loads((out / "results.json").read_text())["status"]
    # Every stage reported finished once over the four processes: none was completed twice.
    assert sorted(_done_stages(stderr)) == sorted(stages)
    assert "view/transfer_cube/normal/depth_rgb" in stages  # the stage that writes depth-as-RGB videos
    for noise in ("Svt[info]", "Svt[warn]", "Map:", "Cannot enable progress bars", "Traceback"):
        assert noise not in stderr, f"{noise!r} in the bench's console output"


def _done_stages(stderr: str) -> list[str]:
    """Stages a bench process reported finished ("done: <stage> in N s")."""
    return [line.split()[1] for line in stderr.splitlines() if line.startswith("done: ")]


@pytest.mark.slow
def test_smoke_stages_killed_midway_give_what_uninterrupted_ones_give(smoke_run, tmp_path):
    """The training and the evaluation that were killed, run again in another work dir with LeRobot's
    CLIs started as true subprocesses (the smoke run forked them from its fork server): the evaluation
    uninterrupted on the same checkpoints, the training resumed from the checkpoint it was killed after
    (step 2). The same weights, held-out errors and episode rewards.

    (A training resumed at step 2 does not end bit-equal to one never stopped, so the comparison is with
    a resume from the same checkpoint; likely because LeRobot restores the RNG state, then draws from it
    again when it makes the data loader's iterator.)"""
    from safetensors.torch import load_file

    work, out, _, _ = smoke_run
    fresh, fresh_out = tmp_path / "work", tmp_path / "out"
    shutil.copytree(work / "datasets", fresh / "datasets")
    label, evaluated = "act_depth_trainable_norm", "focal_cvae~seed2000"
    task = "AlohaTransferCube-v0"
    shutil.copytree(work / "train" / evaluated, fresh / "train" / evaluated)
    checkpoints = Path("train") / KILLED_TRAINING / "checkpoints"
    shutil.copytree(work / checkpoints / "000002", fresh / checkpoints / "000002")
    (fresh / checkpoints / "last").symlink_to("000002")  # as LeRobot had left it when it was killed
    selected = (f"train/{label}/*", f"offline/{label}/*", f"eval/{evaluated}/transfer_cube/normal*")
    env = {k: v for k, v in os.environ.items() if k != FORK_SERVER_FLAG}
    done = subprocess.run(
        [*smoke_cmd(fresh, fresh_out), "--only", *selected],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    for only in selected:
        assert f"done: {only.rstrip('*').rstrip('/')}" in done.stderr, (only, done.stderr[-2000:])
    assert "--resume=true" in (fresh / "logs" / f"train_{label}_transfer_cube.log").read_text()
    for step in ("000002", "000004"):
        resumed, again = (
            load_file(w / checkpoints / step / "pretrained_model" / "model.safetensors")
            for w in (work, fresh)
        )
        assert resumed.keys() == again.keys()
        assert all(torch.equal(resumed[k], again[k]) for k in resumed), step
    # Held-out errors of the two trainings agree to float noise (measured: 1e-9 relative).
    curve = json.loads((out / "results.json").read_text())["offline"][TRANSFER_CUBE][label]
    again = json.loads((fresh / "offline.json").read_text())["transfer_cube"][label]
    assert again["steps"] == curve["steps"]
    for key in ("action_l1", "action_l1_depth_blanked", "action_l1_rgb_blanked"):
        assert again[key] == [None if v is None else pytest.approx(v, rel=1e-6) for v in curve[key]], key
    for folder in (Path("eval") / evaluated, Path("eval-checkpoints") / "000002" / evaluated):
        rewards = [
            json.loads((w / folder / task / "normal" / "eval_info.json").read_text())["per_task"][0][
                "metrics"
            ]["max_rewards"]
            for w in (work, fresh)
        ]
        assert rewards[0] == rewards[1], folder
