"""Turn a scripted policy into a joint-space demonstration, without rendering anything.

Two phases, as in the ACT scripted demos:

1. End-effector rollout: gym-aloha's mocap task (`gym_aloha.tasks.sim_end_effector` on its
   `bimanual_viperx_end_effector_*.xml`) follows the waypoints; the joint positions it passes through
   become the joint-space action sequence (grippers: the commanded opening, not the blocked finger
   position, so a closed gripper keeps squeezing).
2. Joint-space screening: the actions are replayed in gym-aloha's joint-position task and scored with its
   contact reward. Physics is deterministic, so a seed that reaches reward 4 here reaches it again in the
   rendered replay; only those seeds are ever rendered.

Departure from stock gym-aloha: its welds are soft (solimp 0.25) and the arm joints have 30-60 N m of
friction loss, so on MuJoCo 3 the gripper lags its mocap target by 1-2 cm and sags under load, which
made the original ACT waypoints fail most grasps. At construction we stiffen the two weld constraints
(`WELD_SOLIMP`), which turns the mocap rollout into an accurate inverse-kinematics solver; the joint-space
task that is scored and rendered is untouched.

Nothing here calls a task's `get_observation` (it renders three 480x640 views per step) or its
`initialize_episode` (it samples object poses from the global NumPy RNG or reads the `BOX_POSE` global).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from dm_control import mujoco
from dm_control.suite import base
from gym_aloha.constants import ASSETS_DIR, DT, START_ARM_POSE
from gym_aloha.tasks.sim import InsertionTask, TransferCubeTask
from gym_aloha.tasks.sim_end_effector import InsertionEndEffectorTask, TransferCubeEndEffectorTask

from lerobot_focal.constants import ARM_QPOS_DIM, SUCCESS_REWARD, TASK_IDS
from lerobot_focal.demos.scripted_policy import insertion_waypoints, transfer_cube_waypoints
from lerobot_focal.demos.waypoints import Waypoint, interpolate, validate_trajectory
from lerobot_focal.envs import aloha_rgbd_env

EPISODE_LENGTH = 400  # control steps (8 s at 50 Hz), gym-aloha's and ACT's episode length
# Stiff weld: impedance 0.95-0.99 (stock: 0.25) with the stock 0.01 s time constant.
WELD_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class TaskSpec:
    """What the demo pipeline needs to know about one gym-aloha task.

    Attributes:
        name: task name used on the command line.
        ee_task: factory of the dm_control end-effector task (only `before_step`, `get_qpos`,
            `initialize_robots` are used).
        joint_task: factory of the dm_control joint-space task (only `before_step`, `get_reward`).
        waypoints: (init_left, init_right, object_poses) -> (left, right) waypoints.
    """

    name: str
    ee_task: Callable[[], base.Task]
    joint_task: Callable[[], base.Task]
    waypoints: Callable[
        [np.ndarray, np.ndarray, np.ndarray], tuple[tuple[Waypoint, ...], tuple[Waypoint, ...]]
    ]

    def sample_object_poses(self, seed: int) -> np.ndarray:
        """Initial object poses for `seed`, (7,) per object, concatenated: gym-aloha's own sampler, so
        seed s gives the same scene as the env's reset with seed s."""
        return aloha_rgbd_env.sample_object_poses(TASK_IDS[self.name], seed)

    @property
    def ee_xml(self) -> str:
        """End-effector (mocap) MJCF file of this task in gym-aloha's assets."""
        return f"bimanual_viperx_end_effector_{self.name}.xml"

    @property
    def joint_xml(self) -> str:
        """Joint-space MJCF file of this task in gym-aloha's assets."""
        return f"bimanual_viperx_{self.name}.xml"


TASKS: dict[str, TaskSpec] = {
    "transfer_cube": TaskSpec(
        name="transfer_cube",
        ee_task=TransferCubeEndEffectorTask,
        joint_task=TransferCubeTask,
        waypoints=lambda left, right, poses: transfer_cube_waypoints(
            init_left=left, init_right=right, cube_pose=poses[:7]
        ),
    ),
    "insertion": TaskSpec(
        name="insertion",
        ee_task=InsertionEndEffectorTask,
        joint_task=InsertionTask,
        waypoints=lambda left, right, poses: insertion_waypoints(
            init_left=left, init_right=right, peg_pose=poses[:7], socket_pose=poses[7:14]
        ),
    ),
}


def get_task_spec(task: str) -> TaskSpec:
    """Looks up a task by name, with an error that lists the valid names."""
    if task not in TASKS:
        raise ValueError(f"`task` must be one of {sorted(TASKS)}. Got {task!r}.")
    return TASKS[task]


@dataclass(frozen=True)
class ScriptedDemo:
    """One screened demonstration.

    Attributes:
        task: task name.
        seed: seed of the object poses.
        object_poses: (7 * num_objects,) initial object poses (xyz + quaternion each), before they fall.
        actions: (EPISODE_LENGTH, 14) joint-space actions in gym-aloha's order (6 arm joints in rad and a
            normalised gripper opening, left arm then right arm).
        max_reward: highest reward of the joint-space replay (0-4).
    """

    task: str
    seed: int
    object_poses: np.ndarray
    actions: np.ndarray
    max_reward: int

    @property
    def success(self) -> bool:
        return self.max_reward >= SUCCESS_REWARD


def _substeps(physics: mujoco.Physics) -> int:
    return int(round(DT / physics.model.opt.timestep))


class EndEffectorSim:
    """gym-aloha's mocap task for one task, reusable across seeds (no rendering)."""

    def __init__(self, spec: TaskSpec) -> None:
        self.spec = spec
        self.physics = mujoco.Physics.from_xml_path(str(ASSETS_DIR / spec.ee_xml))
        self.physics.model.eq_solimp[:] = WELD_SOLIMP
        self.task = spec.ee_task()
        self.n_substeps = _substeps(self.physics)

    def reset(self, object_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Puts the arms in the start pose and the objects at `object_poses`.

        Returns:
            The (7,) start mocap poses (xyz, quaternion) of the left and the right gripper.
        """
        with self.physics.reset_context():
            self.task.initialize_robots(self.physics)
            self.physics.data.qpos[ARM_QPOS_DIM : ARM_QPOS_DIM + len(object_poses)] = object_poses
        data = self.physics.data
        left = np.concatenate([data.mocap_pos[0], data.mocap_quat[0]])
        right = np.concatenate([data.mocap_pos[1], data.mocap_quat[1]])
        return left, right

    def rollout(self, object_poses: np.ndarray, episode_length: int = EPISODE_LENGTH) -> np.ndarray:
        """Follows the task's waypoints and records the joint positions reached.

        Args:
            object_poses: initial object poses, (7 * num_objects,).
            episode_length: number of control steps.

        Returns:
            (episode_length, 14) joint-space actions: action t is the joint position reached after the
            end-effector command of step t, with the commanded gripper opening.
        """
        init_left, init_right = self.reset(object_poses)
        left, right = self.spec.waypoints(init_left, init_right, object_poses)
        validate_trajectory(left)
        validate_trajectory(right)
        actions = np.empty((episode_length, 14))
        for t in range(episode_length):
            command_left, command_right = interpolate(left, t), interpolate(right, t)
            self.task.before_step(np.concatenate([command_left, command_right]), self.physics)
            self.physics.step(self.n_substeps)
            actions[t] = self.task.get_qpos(self.physics)
            actions[t, 6], actions[t, 13] = command_left[7], command_right[7]
        return actions


class JointSim:
    """gym-aloha's joint-position task for one task, scored without rendering."""

    def __init__(self, spec: TaskSpec) -> None:
        self.physics = mujoco.Physics.from_xml_path(str(ASSETS_DIR / spec.joint_xml))
        self.task = spec.joint_task()
        self.n_substeps = _substeps(self.physics)

    def replay(self, object_poses: np.ndarray, actions: np.ndarray) -> int:
        """Resets to the start pose (as gym-aloha's joint task does) and replays `actions` (T, 14).

        Returns:
            The highest reward reached (0-4).
        """
        with self.physics.reset_context():
            self.physics.data.qpos[:ARM_QPOS_DIM] = START_ARM_POSE
            self.physics.data.ctrl[:] = START_ARM_POSE
            self.physics.data.qpos[ARM_QPOS_DIM : ARM_QPOS_DIM + len(object_poses)] = object_poses
        max_reward = 0
        for action in actions:
            self.task.before_step(action, self.physics)
            self.physics.step(self.n_substeps)
            max_reward = max(max_reward, int(self.task.get_reward(self.physics)))
        return max_reward


class DemoGenerator:
    """Scripted rollout + joint-space screening for one task; keeps both simulations loaded."""

    def __init__(self, task: str) -> None:
        self.spec = get_task_spec(task)
        self._ee = EndEffectorSim(self.spec)
        self._joint = JointSim(self.spec)

    def __call__(self, seed: int, episode_length: int = EPISODE_LENGTH) -> ScriptedDemo:
        """Builds and screens the demonstration of `seed` (nothing rendered)."""
        object_poses = self.spec.sample_object_poses(seed)  # float64 already
        actions = self._ee.rollout(object_poses, episode_length)
        max_reward = self._joint.replay(object_poses, actions)
        return ScriptedDemo(
            task=self.spec.name, seed=seed, object_poses=object_poses, actions=actions, max_reward=max_reward
        )
