"""The exception of mistakes a user can fix (a busy folder, a missing or mislabelled input).

Our command-line tools (`lerobot-focal-record-sim`, `lerobot-focal-report`, `lerobot-focal-bench`)
catch `UserError`, print `<prog>: error: <message>` to stderr and exit with code 2, without a
traceback; any other exception is a bug and keeps its traceback. This module imports only the standard
library, so every package (policy, envs, demos, bench, cli) may use it.
"""

import importlib.util

# `pip install lerobot_policy_focal_cvae` is the policy alone; the sim env, the recorder and the bench need
# the `sim` extra (MuJoCo, gym-aloha): the modules that tell whether it is installed.
SIM_EXTRA_MODULES = ("mujoco", "gym_aloha")


class UserError(Exception):
    """An error whose message tells the user what to change; CLIs print it without a traceback."""


def missing_sim_extra(command: str) -> str | None:
    """None if the `sim` extra is installed, else the message that tells `command`'s user how to get it."""
    missing = [m for m in SIM_EXTRA_MODULES if importlib.util.find_spec(m) is None]
    if not missing:
        return None
    return (
        f"{command} needs the simulation extra ({', '.join(missing)} not installed): "
        "pip install 'lerobot_policy_focal_cvae[sim]' (or '[bench]' for the benchmark's plots too). "
        "The policy alone (lerobot-train / lerobot-eval with --policy.type=focal_cvae) does not need it."
    )
