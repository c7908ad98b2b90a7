"""Waypoint interpolation and quaternion helpers."""

import numpy as np
import pytest

from lerobot_focal.demos.waypoints import (
    Waypoint,
    as_quat,
    axis_angle_quat,
    interpolate,
    quat_mul,
    slerp,
    validate_trajectory,
)

IDENTITY = (1.0, 0.0, 0.0, 0.0)


def _trajectory() -> tuple[Waypoint, ...]:
    return (
        Waypoint(t=0, xyz=(0.0, 0.0, 0.0), quat=IDENTITY, gripper=0.0),
        Waypoint(t=10, xyz=(1.0, 2.0, -1.0), quat=axis_angle_quat((0, 0, 1), 90.0), gripper=1.0),
    )


def test_interpolate_hits_waypoints_and_midpoint():
    trajectory = _trajectory()
    np.testing.assert_allclose(interpolate(trajectory, 0), [0, 0, 0, *IDENTITY, 0])
    mid = interpolate(trajectory, 5)
    np.testing.assert_allclose(mid[:3], [0.5, 1.0, -0.5])
    np.testing.assert_allclose(mid[7], 0.5)
    # Halfway along a 90 degree turn about z is a 45 degree turn.
    np.testing.assert_allclose(mid[3:7], axis_angle_quat((0, 0, 1), 45.0), atol=1e-12)
    # After the last waypoint its pose is held.
    np.testing.assert_allclose(interpolate(trajectory, 50), interpolate(trajectory, 10))


def test_slerp_stays_unit_and_takes_short_way():
    a = np.array(axis_angle_quat((1, 0, 0), 10.0))
    b = -np.array(axis_angle_quat((1, 0, 0), 30.0))  # same rotation as +q
    for fraction in np.linspace(0, 1, 7):
        q = slerp(a, b, fraction)
        assert np.isclose(np.linalg.norm(q), 1.0)
    np.testing.assert_allclose(slerp(a, b, 0.5), axis_angle_quat((1, 0, 0), 20.0), atol=1e-12)


def test_quat_mul_composes_rotations():
    quarter = axis_angle_quat((0, 1, 0), 45.0)
    np.testing.assert_allclose(quat_mul(quarter, quarter), axis_angle_quat((0, 1, 0), 90.0), atol=1e-12)
    assert as_quat((2.0, 0.0, 0.0, 0.0)) == IDENTITY


def test_waypoint_is_frozen():
    waypoint = _trajectory()[0]
    with pytest.raises(AttributeError):
        waypoint.t = 3


def test_validate_trajectory_errors():
    with pytest.raises(ValueError, match="at least one Waypoint"):
        validate_trajectory(())
    late = Waypoint(t=5, xyz=(0.0, 0.0, 0.0), quat=IDENTITY, gripper=0.0)
    with pytest.raises(ValueError, match="first Waypoint must have t=0"):
        validate_trajectory((late,))
    start = _trajectory()[0]
    with pytest.raises(ValueError, match="strictly increase"):
        validate_trajectory((start, late, late))
    validate_trajectory(_trajectory())
