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


class ConfigError(ValueError):
    """An invalid field of one of our configs (the env's, the policy's): a ValueError, whose message names
    the field, the value and the valid choices."""


def one_line_config_errors() -> None:
    """Make an invalid field of our configs end a LeRobot CLI with one line, `<prog>: error: <message>`.

    draccus turns the ConfigError raised while it builds a config into "Couldn't instantiate class ...",
    and `lerobot-eval --env.scene=...` then dies with a 50-line traceback whose reason is in the middle.
    The hook prints the reason alone when an uncaught exception has a ConfigError in its chain, and
    leaves every other exception to the hook it replaces. Installed once, when our config modules load.
    """
    import sys

    if getattr(sys.excepthook, "_lerobot_focal", False):
        return
    previous = sys.excepthook

    def hook(exc_type, exc, tb):
        cause = exc
        while cause is not None and not isinstance(cause, ConfigError):
            cause = cause.__cause__ or cause.__context__
        if cause is None:
            previous(exc_type, exc, tb)
            return
        prog = sys.argv[0].rsplit("/", 1)[-1] if sys.argv and sys.argv[0] else "python"
        sys.stderr.write(f"{prog}: error: {cause}\n")

    hook._lerobot_focal = True
    sys.excepthook = hook
