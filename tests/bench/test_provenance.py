"""Provenance: demo fingerprints, preset hashes, and the refusal to put runs of different ones in a table."""

import dataclasses

import pytest

from lerobot_focal.bench.presets import SMOKE
from lerobot_focal.bench.provenance import (
    check_comparable,
    demo_fingerprint,
    preset_hash,
    run_provenance,
    stream_fingerprints,
    training_settings,
    trajectory_fingerprint,
)
from lerobot_focal.errors import UserError
from tests.policy.tiny_dataset import write_tiny_rgbd_dataset


def test_a_fingerprint_sees_trajectories_and_pixels_per_stream(tmp_path):
    a = write_tiny_rgbd_dataset(tmp_path / "a", repo_id="local/a")
    again = write_tiny_rgbd_dataset(tmp_path / "again", repo_id="local/again")  # the same recording again
    b = write_tiny_rgbd_dataset(tmp_path / "b", repo_id="local/b", depth=False)  # same demos, RGB only
    c = write_tiny_rgbd_dataset(tmp_path / "c", repo_id="local/c", frames=21)  # other demos
    assert demo_fingerprint(a.root) == demo_fingerprint(again.root) and len(demo_fingerprint(a.root)) == 16
    # The same trajectories: one trajectory fingerprint; the RGB-only view lacks the depth stream.
    assert trajectory_fingerprint(a.root) == trajectory_fingerprint(b.root) != trajectory_fingerprint(c.root)
    assert demo_fingerprint(a.root) != demo_fingerprint(b.root)
    streams = stream_fingerprints(a.root)
    assert sorted(streams) == ["observation.images.top", "observation.images.top_depth"]
    assert stream_fingerprints(b.root) == {"observation.images.top": streams["observation.images.top"]}
    # Other pixels, same trajectories (a re-rendered scene): another fingerprint, the same trajectory one.
    video = next((a.root / "videos" / "observation.images.top").rglob("*.mp4"))
    video.write_bytes(video.read_bytes() + b"\0")
    assert stream_fingerprints(a.root)["observation.images.top"] != streams["observation.images.top"]
    assert demo_fingerprint(a.root) != demo_fingerprint(again.root)
    assert trajectory_fingerprint(a.root) == trajectory_fingerprint(again.root)
    with pytest.raises(UserError, match="not a LeRobotDataset"):
        demo_fingerprint(tmp_path / "nothing")


def test_a_run_record_names_its_recording_and_its_view(tmp_path):
    recording = write_tiny_rgbd_dataset(tmp_path / "rec", repo_id="local/rec")
    view = write_tiny_rgbd_dataset(tmp_path / "rec_rgb", repo_id="local/rec_rgb", depth=False)
    record = run_provenance(SMOKE, view.root, recording=recording.root)
    assert record["demo_fingerprint"] == demo_fingerprint(recording.root)
    assert record["view_fingerprint"] == demo_fingerprint(view.root) != record["demo_fingerprint"]
    assert record["trajectory_fingerprint"] == trajectory_fingerprint(view.root)
    assert list(record["stream_fingerprints"]) == ["observation.images.top"]
    assert record["demos"] == str(view.root)


def test_the_preset_hash_changes_with_training_settings_only():
    assert preset_hash(SMOKE) == preset_hash(dataclasses.replace(SMOKE))
    assert preset_hash(SMOKE) != preset_hash(dataclasses.replace(SMOKE, batch_size=3))
    # Another model: the cpu preset's, and the paper's (which sets a loss and saliency sites the hash's
    # size keys hold, and trunk weights they do not).
    hashes = {preset_hash(dataclasses.replace(SMOKE, policy_preset=p)) for p in (None, "focal_cvae_cpu")}
    assert preset_hash(SMOKE) not in hashes and len(hashes) == 2
    paper = training_settings(dataclasses.replace(SMOKE, policy_preset="focal_cvae_paper"))["size"]
    assert paper["reconstruction_loss"] == "mse" and "pretrained_backbone_weights" in paper
    # Which runs exist and how they are evaluated leave the trained runs comparable.
    evaluation = dataclasses.replace(
        SMOKE, eval_episodes=7, eval_scenes=("normal",), seeds=(5,), name="other"
    )
    assert preset_hash(SMOKE) == preset_hash(evaluation)


def _record(fingerprint, preset="p1"):
    return {"demo_fingerprint": fingerprint, "preset_hash": preset}


def test_runs_of_other_demos_or_presets_are_refused_or_marked():
    assert check_comparable({"act": _record("f1"), "focal_cvae": _record("f1")}) == []
    mixed = {"act": _record("f1"), "act_depth": _record("f2"), "focal_cvae": _record("f1", "p2")}
    with pytest.raises(UserError, match="act_depth") as refused:
        check_comparable(mixed)
    assert "--allow-mixed-provenance" in str(refused.value)
    notes = check_comparable(mixed, allow_mixed=True)
    assert notes == [
        "different demonstrations (demo_fingerprint, normal): f1: act, focal_cvae; f2: act_depth",
        "different preset settings (preset_hash): p1: act, act_depth; p2: focal_cvae",
    ]
    # Runs trained in another scene learn from that scene's demos: compared among themselves only.
    by_scene = {
        "act/AlohaTransferCube-v0": _record("f1"),
        "focal_cvae~seed2000/AlohaTransferCube-v0": _record("f1"),
        "act@background_color/AlohaTransferCube-v0": _record("b1"),
        "focal_cvae@background_color~seed2000/AlohaTransferCube-v0": _record("b1"),
    }
    assert check_comparable(by_scene) == []
    by_scene["focal_cvae@background_color~seed2000/AlohaTransferCube-v0"] = _record("b2")
    with pytest.raises(UserError, match="demo_fingerprint, AlohaTransferCube-v0 background_color"):
        check_comparable(by_scene)
    assert check_comparable({"act": _record("f1"), "old": None}, allow_mixed=True) == [
        "no provenance recorded for old"
    ]


def test_the_report_says_which_machines_the_runs_trained_on():
    from lerobot_focal.bench.report.render.markdown import _provenance_lines

    def record(machine, precision="bf16 autocast", commit="abc"):
        return {
            "commit": commit,
            "demo_fingerprint": "f",
            "preset_hash": "h",
            "precision": precision,
            "versions": {"lerobot": "0.6.1", "torch": "2.11", "mujoco": "3.8"},
            "machine": machine,
        }

    records = {
        "a/t": record("x86_64, AMD EPYC (avx512_bf16)"),
        "b/t": record("x86_64, AMD EPYC (avx512_bf16)"),
        "c/t": record("x86_64, 1 torch CPU threads", "fp32", "def"),
    }
    trained = (
        "- trained by: x86_64, 1 torch CPU threads, fp32, commit `def` (1 run(s)); "
        "x86_64, AMD EPYC (avx512_bf16), bf16 autocast, commit `abc` (2 run(s))"
    )
    assert _provenance_lines(records, [])[-1] == trained
    # Mixed provenance still names the machines, precisions and commits of the runs.
    lines = _provenance_lines(records, ["different preset settings"])
    assert lines == ["- **mixed provenance**, marked as asked: different preset settings", trained]
    old = {"d/t": {"commit": None, "demo_fingerprint": "f", "preset_hash": "h", "versions": {}}}
    assert _provenance_lines(old, [])[-1] == (
        "- trained by: machine not recorded, precision not recorded, commit `commit not recorded` (1 run(s))"
    )


def test_a_run_in_training_is_read_by_its_starting_record_until_its_final_one_replaces_it(tmp_path):
    from lerobot_focal.bench.provenance import read_provenance, write_provenance, write_training_provenance

    train_dir = tmp_path / "train" / "focal_cvae" / "AlohaTransferCube-v0"
    assert read_provenance(train_dir) is None
    # lerobot-train refuses an output folder that exists: the starting record goes beside it.
    start = {"commit": "start", "demo_fingerprint": "f", "preset_hash": "h"}
    write_training_provenance(train_dir, start)
    assert not train_dir.exists()
    train_dir.mkdir(parents=True)  # lerobot-train's first checkpoint
    assert read_provenance(train_dir) == start
    # A report written now compares it with the finished runs, no override needed.
    assert check_comparable({"focal_cvae": read_provenance(train_dir), "act": start | {"commit": "x"}}) == []
    write_provenance(train_dir, start | {"commit": "end"})
    assert read_provenance(train_dir)["commit"] == "end"
    assert [p.name for p in train_dir.parent.iterdir()] == ["AlohaTransferCube-v0"]
