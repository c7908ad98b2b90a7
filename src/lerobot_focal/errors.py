"""The exception of mistakes a user can fix (a busy folder, a missing or mislabelled input).

Our command-line tools (`lerobot-focal-record-sim`, `lerobot-focal-report`, `lerobot-focal-bench`)
catch `UserError`, print `<prog>: error: <message>` to stderr and exit with code 2, without a
traceback; any other exception is a bug and keeps its traceback. This module imports nothing, so every
package (policy, envs, demos, bench, scripts) may use it.
"""


class UserError(Exception):
    """An error whose message tells the user what to change; CLIs print it without a traceback."""
