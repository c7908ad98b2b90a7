"""End-effector waypoints and their interpolation.

A scripted demonstration is two lists of `Waypoint`s, one per gripper, keyed by the control step at which
the gripper should be at that pose. Between two waypoints the position and the gripper opening move
linearly and the orientation along the shortest great-circle arc (slerp), exactly once per control step
of the 50 Hz ALOHA simulation.

Conventions: positions in metres in the world frame of the gym-aloha scene (x to the right arm, y away
from the robots' bases, z up); quaternions scalar-first `(w, x, y, z)` like MuJoCo; gripper opening
normalised as in gym-aloha (0 = closed, 1 = open).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Waypoint:
    """Pose the gripper must reach at control step `t`.

    Attributes:
        t: control step (0 = the first observation; one step = 20 ms).
        xyz: target of the gripper's mocap point in metres, world frame.
        quat: target orientation, scalar-first unit quaternion.
        gripper: normalised opening (0 = closed, 1 = open).
    """

    t: int
    xyz: Vec3
    quat: Quat
    gripper: float


def as_vec3(values: Sequence[float] | np.ndarray) -> Vec3:
    """Converts three numbers to the immutable `Vec3` a `Waypoint` stores."""
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def as_quat(values: Sequence[float] | np.ndarray) -> Quat:
    """Converts four numbers to a normalised, immutable scalar-first quaternion."""
    q = np.asarray(values, dtype=np.float64)
    q = q / np.linalg.norm(q)
    w, x, y, z = (float(v) for v in q)
    return (w, x, y, z)


def axis_angle_quat(axis: Sequence[float], degrees: float) -> Quat:
    """Quaternion of a rotation of `degrees` about `axis` (need not be unit length)."""
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, dtype=np.float64), np.deg2rad(degrees))
    return as_quat(q)


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product `a * b` (apply `b` first, then `a`, for rotations of vectors)."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return as_quat(out)


def slerp(a: Sequence[float], b: Sequence[float], fraction: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions `a` and `b`, shape (4,)."""
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    dot = float(qa @ qb)
    if dot < 0.0:  # q and -q are the same rotation: take the short way round
        qb, dot = -qb, -dot
    if dot > 0.9995:  # nearly parallel: linear interpolation is exact to float precision
        q = qa + fraction * (qb - qa)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1.0 - fraction) * theta) * qa + np.sin(fraction * theta) * qb) / np.sin(theta)


def validate_trajectory(trajectory: Sequence[Waypoint]) -> None:
    """Raises `ValueError` unless the waypoints start at t=0 and their times strictly increase."""
    if not trajectory:
        raise ValueError("`trajectory` must hold at least one Waypoint. Got an empty sequence.")
    times = [wp.t for wp in trajectory]
    if times[0] != 0:
        raise ValueError(f"The first Waypoint must have t=0. Got t={times[0]!r}.")
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ValueError(f"Waypoint times must strictly increase. Got {times!r}.")


def interpolate(trajectory: Sequence[Waypoint], t: int) -> np.ndarray:
    """End-effector command at control step `t`.

    Args:
        trajectory: waypoints with strictly increasing `t`, the first at t=0.
        t: control step; steps after the last waypoint hold its pose.

    Returns:
        (8,) float64: xyz (3), quaternion (4), gripper opening (1), the layout of one arm's half of
        gym-aloha's end-effector action.
    """
    if t >= trajectory[-1].t:
        last = trajectory[-1]
        return np.array([*last.xyz, *last.quat, last.gripper])
    for start, end in zip(trajectory, trajectory[1:], strict=False):
        if start.t <= t < end.t:
            fraction = (t - start.t) / (end.t - start.t)
            xyz = np.asarray(start.xyz) + fraction * (np.asarray(end.xyz) - np.asarray(start.xyz))
            quat = slerp(start.quat, end.quat, fraction)
            gripper = start.gripper + fraction * (end.gripper - start.gripper)
            return np.array([*xyz, *quat, gripper])
    raise ValueError(f"`t` must be >= 0. Got {t!r}.")
