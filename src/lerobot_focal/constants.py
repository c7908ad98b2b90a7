"""Names and numbers that the policy, the env, the demos and the bench must agree on.

One definition each, and nothing heavy imported: every layer of the package may import this module
(the import contracts in pyproject.toml allow it), including the ones that must not import each other
(the policy never imports the env, yet both name depth maps the same way).
"""

from types import MappingProxyType
from typing import Final

# Feature keys. A depth map is keyed like its colour image plus this suffix:
# "observation.images.top" -> "observation.images.top_depth"; env key "top" -> "top_depth".
DEPTH_SUFFIX: Final = "_depth"
# Joint velocities, an optional second proprioceptive feature (LeRobot has no constant for it).
OBS_VELOCITY: Final = "observation.velocity"

# gym-aloha task ids, and the short names the recorder, the bench and the examples use for them.
TRANSFER_CUBE: Final = "AlohaTransferCube-v0"
INSERTION: Final = "AlohaInsertion-v0"
TASKS: Final = (TRANSFER_CUBE, INSERTION)
TASK_IDS: Final = MappingProxyType({"transfer_cube": TRANSFER_CUBE, "insertion": INSERTION})


def task_name(text: str) -> str:
    """The short task name of `text`, given as a short name ("transfer_cube") or a gym id
    ("AlohaTransferCube-v0"): every CLI accepts both. ValueError naming both spellings otherwise."""
    by_id = {gym_id: name for name, gym_id in TASK_IDS.items()}
    if text in TASK_IDS:
        return text
    if text in by_id:
        return by_id[text]
    choices = [f"{name} ({gym_id})" for name, gym_id in TASK_IDS.items()]
    raise ValueError(f"Unknown task {text!r}. Valid choices: {', '.join(choices)}.")


# gym-aloha's highest reward: the task is solved (and the episode terminates) when a step scores it.
SUCCESS_REWARD: Final = 4
# MuJoCo qpos[:16] are the two arms (8 each: 6 joints and 2 finger slides); the objects' free joints follow.
ARM_QPOS_DIM: Final = 16

# Depth in millimetres. Readings at or below MIN_VALID_DEPTH_MM are "no measurement": sensors write 0,
# and LeRobot's depth video codec returns a few mm for a stored 0.
MIN_VALID_DEPTH_MM: Final = 10.0
# The env's depth working range in metres; outside it depth reads 0. The recorder quantises [0, max].
DEPTH_MIN_M: Final = 0.1
DEPTH_MAX_M: Final = 3.0

# torchvision ResNets that both trunks (RGB and the 1-channel depth one) can be built from.
RESNET_NAMES: Final = ("resnet18", "resnet34", "resnet50")
# Residual stages a ResNet trunk may keep: up to layer3 or layer4.
RESNET_STAGES: Final = (3, 4)


# The paper, as the model card and the dataset cards cite it.
PAPER_CITATION: Final = """@misc{shen2025focalcvae,
  title       = {Efficient Bi-manipulation using RGBD Multi-model Fusion based on Attention Mechanism},
  author      = {Shen, Jian and Huang, Jiaxin and Song, Zhigong},
  year        = {2025},
  institution = {School of Mechanical Engineering, Jiangnan University, Wuxi 214122, China},
  note        = {Corresponding author: Zhigong Song, song_jnu@jiangnan.edu.cn}
}"""
