"""`lerobot-focal-bench --preset smoke` end to end through the real CLIs, then resumed."""

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_smoke_benchmark_end_to_end_and_resume(tmp_path):
    work, out = tmp_path / "work", tmp_path / "out"
    cmd = [
        str(BIN / "lerobot-focal-bench"),
        "--preset",
        "smoke",
        "--work-dir",
        str(work),
        "--output",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-4000:]

    results = json.loads((out / "results.json").read_text())
    rows = {(r["policy"], r["scene"]) for r in results["phase_success"]}
    assert rows == {
        (c, s) for c in ("act", "act_depth", "focal_cvae") for s in ("normal", "background_color")
    }
    for row in results["phase_success"]:
        touched = row["tasks"]["AlohaTransferCube-v0"]["touched"]
        assert touched["episodes"] == 1 and 0 <= touched["ci_low"] <= touched["percent"] <= touched["ci_high"]
    cost = results["measurements"]["cost"]
    assert set(cost) == {"act", "act_depth", "focal_cvae"}
    assert cost["act_depth"]["gflops"] > cost["act"]["gflops"]  # a second ResNet stream
    assert all(c["params_m"] > 0 and c["latency_ms"] > 0 and c["train_step_s"] > 0 for c in cost.values())
    episodes = {e["scene"]: e for e in results["measurements"]["attention"]}
    assert set(episodes) == {"normal", "background_color"}
    for episode in episodes.values():
        assert len(episode["depth_share"]) == len(episode["reward"]) > 0
        assert all(0 < share < 1 for share in episode["depth_share"])
    # Held-out action error at every saved checkpoint (steps 4 // curve_points 2 = 2 and 4).
    offline = results["offline"]
    assert set(offline) == {"act", "act_depth", "focal_cvae"}
    for label, curve in offline.items():
        assert curve["steps"] == [2, 4]
        assert len(curve["action_l1"]) == 2 and all(math.isfinite(v) and v > 0 for v in curve["action_l1"])
        blanked = curve["action_l1_depth_blanked"]
        if label == "act":  # RGB only: nothing to blank
            assert blanked == [None, None]
        else:
            assert len(blanked) == 2 and all(math.isfinite(v) and v > 0 for v in blanked)
    assert (work / "datasets" / "aloha_transfer_cube_normal_heldout1ep_48x64" / "meta" / "info.json").exists()
    markdown = (out / "results.md").read_text()
    assert "Phase success per scene" in markdown and "Efficiency (paper Table 7)" in markdown
    assert "Held-out action error" in markdown and "| focal_cvae | " in markdown
    assert (out / "phase_success.png").stat().st_size > 0 and (out / "attention_share.png").stat().st_size > 0
    assert (out / "learning_curves.png").stat().st_size > 0
    assert all(s["status"] == "done" for s in results["status"].values())

    # Started again with the same arguments, nothing is redone.
    train_log = work / "logs" / "train_focal_cvae_transfer_cube.log"
    size = train_log.stat().st_size
    start = time.time()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-4000:]
    assert train_log.stat().st_size == size
    assert time.time() - start < 120

    # A report from what is finished, and a stage selection, run nothing either.
    for extra in (["--report-only"], ["--only", "train/*"]):
        again = subprocess.run([*cmd, *extra], capture_output=True, text=True, timeout=600)
        assert again.returncode == 0, again.stderr[-4000:]
        assert train_log.stat().st_size == size
        assert json.loads((out / "results.json").read_text())["phase_success"] == results["phase_success"]

    # The offline stages alone, from the saved checkpoints: the same (deterministic) figures.
    (work / "offline.json").unlink()
    again = subprocess.run([*cmd, "--only", "offline/*"], capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-4000:]
    assert train_log.stat().st_size == size
    assert json.loads((out / "results.json").read_text())["offline"] == offline
