"""Scripted policies: waypoint structure and success in gym-aloha's joint-space task."""

import numpy as np
import pytest

from lerobot_focal.demos.rollout import EPISODE_LENGTH, SUCCESS_REWARD, DemoGenerator, get_task_spec
from lerobot_focal.demos.scripted_policy import CUBE_REST_Z, TRANSFER_CUBE_SEGMENTS, transfer_cube_waypoints
from lerobot_focal.demos.waypoints import validate_trajectory


@pytest.mark.parametrize("task", ["transfer_cube", "insertion"])
def test_waypoints_are_valid_and_start_at_the_first_observation(task):
    spec = get_task_spec(task)
    poses = spec.sample_object_poses(3)
    init_left = np.array([-0.3, 0.5, 0.3, 1.0, 0.0, 0.0, 0.0])
    init_right = np.array([0.3, 0.5, 0.3, 1.0, 0.0, 0.0, 0.0])
    for trajectory in spec.waypoints(init_left, init_right, poses):
        validate_trajectory(trajectory)
        assert trajectory[-1].t == EPISODE_LENGTH
    left, right = spec.waypoints(init_left, init_right, poses)
    np.testing.assert_allclose(left[0].xyz, init_left[:3])
    np.testing.assert_allclose(right[0].xyz, init_right[:3])


def test_transfer_cube_grasps_the_resting_cube():
    cube = np.array([0.1, 0.45, 0.05, 1, 0, 0, 0])  # sampled in mid-air; it falls to CUBE_REST_Z
    pose = np.array([0.3, 0.5, 0.3, 1, 0, 0, 0])
    _, right = transfer_cube_waypoints(init_left=-pose, init_right=pose, cube_pose=cube)
    grasp = next(wp for wp in right if wp.gripper == 0.0 and wp.t > 0)
    assert grasp.xyz[:2] == pytest.approx((0.1, 0.45))
    assert grasp.xyz[2] < CUBE_REST_Z  # below the cube centre, above the table
    assert grasp.xyz[2] > 0.0


def test_transfer_cube_segments_tile_the_episode_at_the_right_arms_waypoints():
    """The segments cover 0-400 without gap; "reach"/"grasp" are the only ones whose targets move with the
    cube, and "grasp" is the gripper closing on it."""
    bounds = list(TRANSFER_CUBE_SEGMENTS.values())
    assert bounds[0][0] == 0 and bounds[-1][1] == EPISODE_LENGTH
    assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:], strict=False))
    pose = np.array([0.3, 0.5, 0.3, 1, 0, 0, 0])
    right = {
        shift: transfer_cube_waypoints(
            init_left=-pose, init_right=pose, cube_pose=np.array([*cube, 1, 0, 0, 0])
        )[1]
        for shift, cube in (("a", (0.1, 0.45, 0.05)), ("b", (0.0, 0.6, 0.05)))
    }
    times = [wp.t for wp in right["a"]]
    assert {start for start, _ in bounds} <= {*times, 0} and {end for _, end in bounds} <= set(times)
    moved = {wp.t for wp, other in zip(right["a"], right["b"], strict=True) if wp.xyz != other.xyz}
    assert moved == {90, 130, 170}  # waypoints inside reach (90, 130) and grasp's end (170)
    start, end = TRANSFER_CUBE_SEGMENTS["grasp"]
    by_t = {wp.t: wp for wp in right["a"]}
    assert by_t[start].gripper == 1.0 and by_t[end].gripper == 0.0


@pytest.mark.parametrize("task", ["transfer_cube", "insertion"])
def test_scripted_demos_succeed(task):
    generator = DemoGenerator(task)
    for seed in (0, 1, 2):
        demo = generator(seed)
        assert demo.actions.shape == (EPISODE_LENGTH, 14)
        assert demo.max_reward == SUCCESS_REWARD, f"{task} seed {seed} reached {demo.max_reward}"
    # Deterministic: the same seed gives the same actions.
    np.testing.assert_array_equal(generator(1).actions, generator(1).actions)


def test_unknown_task_lists_valid_ones():
    with pytest.raises(ValueError, match="`task` must be one of"):
        get_task_spec("fold_laundry")
