"""Scripted RGB-D demonstrations for the ALOHA sim tasks, recorded as LeRobotDataset v3.

waypoints        frozen `Waypoint` and its interpolation
scripted_policy  waypoint trajectories of transfer cube and insertion (pure functions)
rollout          end-effector rollout -> joint actions, joint-space screening (no rendering)
recorder         rendered replay in the `aloha_rgbd` env, one LeRobotDataset per episode
store            crash-safe shards and their merge into the final dataset
session          one resumable, optionally parallel recording run

Importing the package first imports `lerobot_focal.envs.headless_gl`, which selects EGL on a display-less
machine before dm_control loads MuJoCo's GL bindings.
"""

import lerobot_focal.envs.headless_gl  # noqa: F401
