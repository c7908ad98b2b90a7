"""Scripted bimanual policies for ALOHA transfer cube and insertion, as waypoint trajectories.

Each builder is a pure function of the first observation (the two mocap poses the end-effector task
starts from) and of the privileged initial object poses, in the spirit of the ACT scripted demos. The
waypoints command the *mocap point* of each gripper: in gym-aloha's end-effector MJCF the weld has no
explicit relative pose, so MuJoCo 3 takes it from qpos0, which puts the mocap point 0.1347 m ahead of
`gripper_link` along the gripper's x axis - between the finger pads (measured from the mesh vertices:
the pads span 0.064-0.154 m). The mocap point is therefore the grasp centre, and a grasp target is the
object's resting centre plus a small height offset.

Objects are sampled in mid-air (z = 0.05 m) and fall onto the table (top at z = 0) in the first steps, so
the builders aim at the *resting* height, which follows from the object geometry.

Axes: x towards the right arm, y away from the bases, z up; metres; control step t = 20 ms.
"""

from __future__ import annotations

import numpy as np

from lerobot_focal.demos.waypoints import Quat, Vec3, Waypoint, as_quat, as_vec3, axis_angle_quat, quat_mul

GRIPPER_OPEN = 1.0
GRIPPER_CLOSED = 0.0  # unnormalises below the finger ctrlrange, i.e. the fingers close as far as they can

# Resting heights of the object centres on the table (table top at z = 0).
CUBE_REST_Z = 0.02  # red_box half size 0.02 m
PEG_REST_Z = 0.01  # red_peg half height 0.01 m
SOCKET_REST_Z = 0.022  # socket-1 (the bottom plate) sits 0.02 m below the body origin, half height 0.002 m

# Pitch of the gripper when picking from the table: tilted 60 degrees downwards from the start pose.
PICK_PITCH_DEG = 60.0

# Transfer cube.
CUBE_APPROACH_HEIGHT = 0.08  # above the resting cube centre before descending
CUBE_GRASP_DZ = -0.015  # grasp 5 mm above the table: fingers close on the lower half of the cube
TRANSFER_MEET_XYZ = (0.0, 0.5, 0.25)  # where the cube changes hands, in mid-air above the table centre
LEFT_MEET_OFFSET = (-0.1, 0.0, -0.02)  # left gripper waits 10 cm to the left, 2 cm lower
LEFT_GRASP_OFFSET = (0.02, 0.0, -0.02)  # left gripper closes 2 cm past the meet point, onto the cube
RIGHT_PRE_MEET_OFFSET = (0.05, 0.0, 0.0)
RIGHT_RETREAT_OFFSET = (0.1, 0.0, 0.0)
# A transfer-cube demo cut at the right arm's waypoints, [start, end) in steps: only "reach" and "grasp"
# depend on where the cube lies (what a camera must see); from "carry" on, every target is a fixed point.
TRANSFER_CUBE_SEGMENTS = {
    "reach": (0, 130),  # above the cube, then down around it
    "grasp": (130, 170),  # close on it
    "carry": (170, 220),  # lift it to the meet point
    "handover": (220, 310),  # hold it there until the left gripper has it
    "retreat": (310, 400),
}

# Insertion.
INSERTION_APPROACH_HEIGHT = 0.08
PEG_GRASP_DZ = 0.01  # grasp the peg 1 cm above its centre (it is 2 cm tall)
SOCKET_GRASP_DZ = 0.0
INSERTION_MEET_XYZ = (0.0, 0.5, 0.15)
INSERTION_PRE_MEET_DX = 0.1  # each gripper first aligns 10 cm from the meet point
INSERTION_FINAL_DX = 0.05  # then pushes to 5 cm: the peg tip reaches the pin inside the socket
PEG_LIFT_DZ = 0.00715  # the peg is held this much higher so it enters the socket's centre


def _pick_quat(start_quat: np.ndarray, pitch_deg: float) -> Quat:
    """Start orientation pitched about the world y axis (towards the table for the arm's facing)."""
    return quat_mul(start_quat, axis_angle_quat((0.0, 1.0, 0.0), pitch_deg))


def _offset(base: tuple[float, float, float] | np.ndarray, delta: tuple[float, float, float]) -> tuple:
    return as_vec3(np.asarray(base, dtype=np.float64) + np.asarray(delta, dtype=np.float64))


def _start(pose: np.ndarray) -> Waypoint:
    return Waypoint(t=0, xyz=as_vec3(pose[:3]), quat=as_quat(pose[3:7]), gripper=GRIPPER_CLOSED)


def transfer_cube_waypoints(
    *, init_left: np.ndarray, init_right: np.ndarray, cube_pose: np.ndarray
) -> tuple[tuple[Waypoint, ...], tuple[Waypoint, ...]]:
    """Right arm picks the cube and lifts it to the meet point, where the left arm takes it over.

    Args:
        init_left: (7,) start mocap pose of the left gripper: xyz, quaternion (w, x, y, z).
        init_right: (7,) start mocap pose of the right gripper.
        cube_pose: (7,) initial cube pose (xyz, quaternion); only x and y are used because the cube
            falls straight onto the table before the gripper arrives.

    Returns:
        (left, right) waypoint tuples covering steps 0-400.
    """
    cube = np.array([cube_pose[0], cube_pose[1], CUBE_REST_Z])
    right_quat = _pick_quat(init_right[3:], -PICK_PITCH_DEG)
    left_quat = axis_angle_quat((1.0, 0.0, 0.0), 90.0)  # fingers vertical, facing the right gripper
    meet = TRANSFER_MEET_XYZ
    left_wait = _offset(meet, LEFT_MEET_OFFSET)
    left_grasp = _offset(meet, LEFT_GRASP_OFFSET)
    grasp = _offset(cube, (0.0, 0.0, CUBE_GRASP_DZ))
    left = (
        _start(init_left),
        Waypoint(t=100, xyz=left_wait, quat=left_quat, gripper=GRIPPER_OPEN),  # wait beside the meet point
        Waypoint(t=260, xyz=left_grasp, quat=left_quat, gripper=GRIPPER_OPEN),  # slide in around the cube
        Waypoint(t=310, xyz=left_grasp, quat=left_quat, gripper=GRIPPER_CLOSED),  # close on the cube
        Waypoint(t=360, xyz=left_wait, quat=left_quat, gripper=GRIPPER_CLOSED),  # pull it away
        Waypoint(t=400, xyz=left_wait, quat=left_quat, gripper=GRIPPER_CLOSED),  # hold
    )
    right = (
        _start(init_right),
        Waypoint(
            t=90, xyz=_offset(cube, (0.0, 0.0, CUBE_APPROACH_HEIGHT)), quat=right_quat, gripper=GRIPPER_OPEN
        ),
        Waypoint(t=130, xyz=grasp, quat=right_quat, gripper=GRIPPER_OPEN),  # descend around the cube
        Waypoint(t=170, xyz=grasp, quat=right_quat, gripper=GRIPPER_CLOSED),  # close
        Waypoint(t=200, xyz=_offset(meet, RIGHT_PRE_MEET_OFFSET), quat=right_quat, gripper=GRIPPER_CLOSED),
        Waypoint(t=220, xyz=as_vec3(meet), quat=right_quat, gripper=GRIPPER_CLOSED),  # present the cube
        Waypoint(t=310, xyz=as_vec3(meet), quat=right_quat, gripper=GRIPPER_OPEN),  # release once held
        Waypoint(t=360, xyz=_offset(meet, RIGHT_RETREAT_OFFSET), quat=right_quat, gripper=GRIPPER_OPEN),
        Waypoint(t=400, xyz=_offset(meet, RIGHT_RETREAT_OFFSET), quat=right_quat, gripper=GRIPPER_OPEN),
    )
    return left, right


def insertion_waypoints(
    *, init_left: np.ndarray, init_right: np.ndarray, peg_pose: np.ndarray, socket_pose: np.ndarray
) -> tuple[tuple[Waypoint, ...], tuple[Waypoint, ...]]:
    """Left arm picks the socket, right arm the peg; both meet above the table and push the peg in.

    Args:
        init_left: (7,) start mocap pose of the left gripper: xyz, quaternion (w, x, y, z).
        init_right: (7,) start mocap pose of the right gripper.
        peg_pose: (7,) initial peg pose; x and y are used.
        socket_pose: (7,) initial socket pose; x and y are used.

    Returns:
        (left, right) waypoint tuples covering steps 0-400.
    """
    peg = np.array([peg_pose[0], peg_pose[1], PEG_REST_Z])
    socket = np.array([socket_pose[0], socket_pose[1], SOCKET_REST_Z])
    left_quat = _pick_quat(init_left[3:], PICK_PITCH_DEG)
    right_quat = _pick_quat(init_right[3:], -PICK_PITCH_DEG)
    meet = INSERTION_MEET_XYZ
    up = (0.0, 0.0, INSERTION_APPROACH_HEIGHT)
    socket_grasp = _offset(socket, (0.0, 0.0, SOCKET_GRASP_DZ))
    peg_grasp = _offset(peg, (0.0, 0.0, PEG_GRASP_DZ))
    left_align = _offset(meet, (-INSERTION_PRE_MEET_DX, 0.0, 0.0))
    left_final = _offset(meet, (-INSERTION_FINAL_DX, 0.0, 0.0))
    right_align = _offset(meet, (INSERTION_PRE_MEET_DX, 0.0, PEG_LIFT_DZ))
    right_final = _offset(meet, (INSERTION_FINAL_DX, 0.0, PEG_LIFT_DZ))
    left = _pick_and_insert(init_left, left_quat, _offset(socket, up), socket_grasp, left_align, left_final)
    right = _pick_and_insert(init_right, right_quat, _offset(peg, up), peg_grasp, right_align, right_final)
    return left, right


def _pick_and_insert(
    init: np.ndarray, quat: Quat, above: Vec3, grasp: Vec3, align: Vec3, final: Vec3
) -> tuple[Waypoint, ...]:
    """One arm's insertion schedule: both arms grasp at the same steps and meet at the same steps."""
    return (
        _start(init),
        Waypoint(t=120, xyz=above, quat=quat, gripper=GRIPPER_OPEN),  # above the object
        Waypoint(t=170, xyz=grasp, quat=quat, gripper=GRIPPER_OPEN),  # descend
        Waypoint(t=220, xyz=grasp, quat=quat, gripper=GRIPPER_CLOSED),  # close
        Waypoint(t=285, xyz=align, quat=quat, gripper=GRIPPER_CLOSED),  # lift and align
        Waypoint(t=340, xyz=final, quat=quat, gripper=GRIPPER_CLOSED),  # insert
        Waypoint(t=400, xyz=final, quat=quat, gripper=GRIPPER_CLOSED),  # hold
    )
