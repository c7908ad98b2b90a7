"""Task phases of the paper (Tables 2-6) in terms of gym-aloha's staged rewards.

gym-aloha scores every step with an integer reward 0-4 from the contacts of the current state:

| reward | AlohaTransferCube-v0                         | AlohaInsertion-v0                               |
| ------ | -------------------------------------------- | ----------------------------------------------- |
| 1      | right gripper touches the cube               | both grippers touch their object                |
| 2      | ... and the cube is off the table (lifted)   | ... and both objects are off the table (grasped) |
| 3      | left gripper touches the cube                | peg touches the socket, both in the air          |
| 4      | ... and the cube is off the table (success)  | peg touches the pin inside the socket (success)  |

The paper reports three phases per task. A phase counts as reached in an episode when the episode's
highest reward is at least the phase's threshold. Transfer cube: touched (1), lifted (2), transferred (4);
insertion: grasped (2), contact (3), inserted (4). Reward 3 of the transfer cube (left finger touches the
cube while it may still lie on the table) is not a phase of the paper.

This module imports nothing heavy: the report command uses it without MuJoCo.
"""

from types import MappingProxyType

from lerobot_focal.constants import INSERTION, SUCCESS_REWARD, TASKS, TRANSFER_CUBE

# Ordered (phase name, lowest reward that reaches it) per task.
PHASES: MappingProxyType[str, tuple[tuple[str, int], ...]] = MappingProxyType(
    {
        TRANSFER_CUBE: (("touched", 1), ("lifted", 2), ("transferred", SUCCESS_REWARD)),
        INSERTION: (("grasped", 2), ("contact", 3), ("inserted", SUCCESS_REWARD)),
    }
)


def check_task(task: str) -> str:
    """Return `task` if it is a supported gym-aloha task id, else raise a `ValueError` listing them."""
    if task not in PHASES:
        raise ValueError(f"`task` must be one of {list(TASKS)}. Got {task!r}.")
    return task


def phase_names(task: str) -> tuple[str, ...]:
    """Names of the paper's phases of `task`, in order."""
    return tuple(name for name, _ in PHASES[check_task(task)])


def highest_phase(task: str, max_reward: float) -> int:
    """Number of phases reached by an episode whose highest reward is `max_reward` (0 to 3).

    Args:
        task: gym-aloha task id, e.g. "AlohaTransferCube-v0".
        max_reward: the episode's highest step reward (0-4), as `lerobot-eval` stores in `max_rewards`.

    Returns:
        0 when no phase was reached, else the 1-based index of the last phase reached.
    """
    reached = 0
    for i, (_, threshold) in enumerate(PHASES[check_task(task)], start=1):
        if max_reward >= threshold:
            reached = i
    return reached


def phases_reached(task: str, max_reward: float) -> dict[str, bool]:
    """Map each phase name of `task` to whether an episode with highest reward `max_reward` reached it."""
    return {name: max_reward >= threshold for name, threshold in PHASES[check_task(task)]}
