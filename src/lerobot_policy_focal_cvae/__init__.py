"""Entry module LeRobot imports by distribution name (`lerobot_policy_focal_cvae`).

Importing it registers the `focal_cvae` policy config and the `aloha_rgbd` env config with LeRobot's
draccus registries, so `lerobot-train --policy.type=focal_cvae` and `--env.type=aloha_rgbd` work
without extra flags.
"""

import lerobot_focal  # noqa: F401  (registers the plugin's configs)
