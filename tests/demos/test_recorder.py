"""The recorded dataset read back through LeRobotDataset: features, values, depth, bad requests."""

import json

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_focal.demos.recorder import (
    DEPTH_MAX_M,
    RecordingSpec,
    build_features,
    depth_quantisation_step_mm,
)
from lerobot_focal.demos.rollout import EPISODE_LENGTH, DemoGenerator
from lerobot_focal.demos.session import record_dataset
from lerobot_focal.demos.store import RecordingStore
from lerobot_focal.envs.aloha_rgbd_env import AlohaRGBDEnv
from tests.demos.conftest import REPO_ID, make_spec, snapshot

RGB, DEPTH = "observation.images.top", "observation.images.top_depth"


@pytest.fixture(scope="module")
def dataset(tiny_recording) -> LeRobotDataset:
    return LeRobotDataset(REPO_ID, root=tiny_recording.root)


def test_dataset_metadata(dataset, tiny_recording):
    assert tiny_recording.num_episodes == 2 and tiny_recording.episodes_recorded_now == 2
    assert dataset.num_episodes == 2
    assert len(dataset) == 2 * EPISODE_LENGTH
    assert dataset.fps == 50
    assert dataset.meta.depth_keys == [DEPTH]
    assert set(dataset.meta.video_keys) == {RGB, DEPTH}
    features = dataset.meta.features
    for key in ("observation.state", "observation.velocity", "action"):
        assert features[key]["dtype"] == "float32"
        assert tuple(features[key]["shape"]) == (14,)
        assert features[key]["names"][0] == "left_arm_waist"
        assert features[key]["names"][13] == "right_arm_gripper"
    assert tuple(features[RGB]["shape"]) == (48, 64, 3)
    assert tuple(features[DEPTH]["shape"]) == (48, 64, 1)
    assert features[DEPTH]["info"]["is_depth_map"] is True
    assert features[DEPTH]["info"]["depth_unit"] == "mm"
    # LeRobot's stats exist for every feature, depth in mm (not divided by 255).
    assert set(build_features(("top",), 48, 64)) <= set(dataset.meta.stats)
    assert float(np.max(dataset.meta.stats[DEPTH]["max"])) > 100.0
    # The staging area holds no leftover shard once merged.
    assert not any(RecordingStore(tiny_recording.root, make_spec()).shards.iterdir())


def test_frames_match_the_scripted_demo_and_the_rendered_depth(dataset):
    demo = DemoGenerator("transfer_cube")(0)  # episode 0 is seed 0 (it succeeds)
    env = AlohaRGBDEnv(
        task="AlohaTransferCube-v0", cameras=("top",), height=48, width=64, depth_max_m=DEPTH_MAX_M
    )
    obs, _ = env.reset(seed=0, options={"object_pose": demo.object_poses})
    checked = {0, 60, 120}
    for t, action in enumerate(demo.actions[: max(checked) + 1]):
        if t in checked:
            item = dataset[t]
            assert item["task"] == env.task_description
            assert item["episode_index"] == 0 and item["frame_index"] == t
            np.testing.assert_array_equal(item["action"].numpy(), action.astype(np.float32))
            np.testing.assert_array_equal(item["observation.state"].numpy(), obs["agent_pos"])
            np.testing.assert_array_equal(item["observation.velocity"].numpy(), obs["velocity"])
            assert item[RGB].shape == (3, 48, 64) and item[RGB].dtype == torch.float32
            rgb_error = np.abs(item[RGB].numpy().transpose(1, 2, 0) * 255 - obs["pixels"]["top"]).mean()
            assert rgb_error < 12.0  # lossy AV1 at a tiny size, but the same picture
            depth = item[DEPTH].numpy()[0]
            rendered = obs["top_depth"][..., 0].astype(np.float64)
            assert item[DEPTH].shape == (1, 48, 64) and item[DEPTH].dtype == torch.float32
            bound = 0.5 * depth_quantisation_step_mm(rendered) + 1e-3
            assert np.all(np.abs(depth - rendered) <= bound), np.abs(depth - rendered).max()
            assert np.all(depth[rendered == 0] == 0)  # "no measurement" survives the round trip
            assert (rendered > 0).mean() > 0.3
        obs, *_ = env.step(action)
    env.close()


def test_quantisation_step_is_sub_millimetre_on_the_table():
    step = depth_quantisation_step_mm(np.array([800.0, 1200.0, 3000.0]))
    assert np.all(step < 1.0)
    assert step[0] < step[1] < step[2]


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"task": "fold_laundry"}, "`task` must be one of"),
        ({"scene": "foggy"}, "`scene` must be one of"),
        ({"cameras": ("top", "moon")}, "`cameras` must be distinct names of"),
        ({"cameras": ()}, "`cameras` must be distinct names of"),
        ({"height": 0}, "`height` must be a positive integer"),
        ({"width": -3}, "`width` must be a positive integer"),
        ({"seed": -1}, "`seed` must be a non-negative integer"),
        ({"severity": 1.2}, r"`severity` must lie in \[0, 1\]"),
    ],
)
def test_bad_spec_errors(overrides, match):
    with pytest.raises(ValueError, match=match):
        make_spec(**overrides)


def test_bad_counts(tmp_path):
    with pytest.raises(ValueError, match="`num_episodes` must be a positive integer"):
        record_dataset(make_spec(), root=tmp_path / "a", num_episodes=0, repo_id=REPO_ID)
    with pytest.raises(ValueError, match="`num_workers` must be a positive integer"):
        record_dataset(make_spec(), root=tmp_path / "a", num_episodes=1, repo_id=REPO_ID, num_workers=0)
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"height": 60}, "features differ from the request"),
        ({"cameras": ("top", "angle")}, "features differ from the request"),
        ({"seed": 7}, "made with other arguments"),
        ({"scene": "dim"}, "made with other arguments"),
        ({"severity": 0.5}, "made with other arguments"),
    ],
)
def test_existing_root_with_other_request_is_refused_untouched(tiny_recording, overrides, match):
    before = snapshot(tiny_recording.root)
    with pytest.raises(ValueError, match=match):
        record_dataset(make_spec(**overrides), root=tiny_recording.root, num_episodes=3, repo_id=REPO_ID)
    assert snapshot(tiny_recording.root) == before


def test_foreign_directory_is_refused_untouched(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not a recording of lerobot-focal-record-sim"):
        record_dataset(make_spec(), root=tmp_path, num_episodes=1, repo_id=REPO_ID)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_finished_recording_is_not_redone(tiny_recording):
    before = snapshot(tiny_recording.root)
    again = record_dataset(make_spec(), root=tiny_recording.root, num_episodes=2, repo_id=REPO_ID)
    assert again.episodes_recorded_now == 0 and again.num_episodes == 2
    after = snapshot(tiny_recording.root)
    assert {k: v for k, v in after.items() if not k.startswith(".record_sim")} == {
        k: v for k, v in before.items() if not k.startswith(".record_sim")
    }
    spec = json.loads((tiny_recording.root / ".record_sim" / "spec.json").read_text())
    assert RecordingSpec.from_json(spec) == make_spec()


def test_swap_interrupted_after_one_part_is_rolled_forward(tiny_recording, tmp_path):
    """The state a kill leaves between two renames of the final swap is completed on the next start."""
    import os
    import shutil

    from lerobot.datasets.aggregate import aggregate_datasets

    root = tmp_path / "rec"
    shutil.copytree(tiny_recording.root, root)
    store = RecordingStore(root, make_spec())
    aggregate_datasets(repo_ids=[REPO_ID], aggr_repo_id=REPO_ID, roots=[root], aggr_root=store.merge_dir)
    store.journal.write_text(json.dumps({"merged_seeds": []}))
    # Killed right after the first part ("meta") was swapped: data/ and videos/ are still the old ones.
    (store.staging / "replaced").mkdir()
    os.rename(root / "meta", store.staging / "replaced" / "meta")
    os.rename(store.merge_dir / "meta", root / "meta")

    with store.open() as opened:  # opening recovers the interrupted swap
        assert opened is store
    assert not store.journal.exists() and not store.merge_dir.exists()
    assert not (store.staging / "replaced").exists()
    dataset = LeRobotDataset(REPO_ID, root=root)
    assert dataset.num_episodes == 2 and len(dataset) == 2 * EPISODE_LENGTH
    assert dataset[len(dataset) - 1]["observation.images.top_depth"].shape == (1, 48, 64)


def test_the_dataset_card_names_the_scene_the_depth_unit_and_the_paper():
    # Rendered by LeRobot's own card builder, as `LeRobotDataset.push_to_hub(**fields)` renders it.
    from lerobot.datasets.utils import create_lerobot_dataset_card

    from lerobot_focal.demos.card import dataset_card_fields
    from lerobot_focal.demos.recorder import RecordingSpec

    spec = RecordingSpec(
        task="transfer_cube", scene="background_color", cameras=("top",), height=120, width=160
    )
    fields = dataset_card_fields(spec, episodes=50)
    card = create_lerobot_dataset_card(license="apache-2.0", **fields)
    text = str(card)
    assert "**`background_color`** scene" in text and "`depth_noise`" in text  # this scene, and the others
    assert "Depth unit: **millimetres**" in text and "observation.images.top_depth" in text
    assert "120 x 160" in text and "@misc{shen2025focalcvae" in text
    assert {"rgbd", "background_color", "LeRobot"} <= set(card.data.tags)


def test_a_recording_at_half_severity_has_the_same_demo_in_other_light(tiny_recording, tmp_path):
    """`--severity` reaches the env: the same seed's actions and depth, a darker image in half-dim light,
    and the dataset card says which severity (a resume checks it: see the refusal test above)."""
    import torch

    from lerobot_focal.demos.card import dataset_card_fields

    spec = make_spec(scene="dim", severity=0.5)
    half = record_dataset(spec, root=tmp_path / "half", num_episodes=1, repo_id=REPO_ID)
    normal = LeRobotDataset(REPO_ID, root=tiny_recording.root)
    dim = LeRobotDataset(REPO_ID, root=half.root)
    frames = range(dim.meta.episodes["length"][0])
    for key in ("action", "observation.state"):
        assert torch.equal(
            torch.stack([dim[i][key] for i in frames]), torch.stack([normal[i][key] for i in frames])
        )
    middle = len(frames) // 2
    assert torch.equal(
        dim[middle]["observation.images.top_depth"], normal[middle]["observation.images.top_depth"]
    )
    assert dim[middle]["observation.images.top"].mean() < normal[middle]["observation.images.top"].mean()
    assert "at severity 0.5" in dataset_card_fields(spec, episodes=1)["dataset_description"]


def test_a_recording_writes_its_intrinsics_beside_its_metadata(tiny_recording):
    record = json.loads((tiny_recording.root / "meta" / "camera_intrinsics.json").read_text())
    info = json.loads((tiny_recording.root / "meta" / "info.json").read_text())
    depth_keys = [k for k in info["features"] if k.endswith("_depth")]
    assert sorted(record) == sorted(depth_keys)
    entry = record[depth_keys[0]]
    height, width = info["features"][depth_keys[0]]["shape"][:2]
    assert (entry["height"], entry["width"]) == (height, width)
    assert entry["cx"] == (width - 1) / 2 and entry["fx"] == entry["fy"] > 0
