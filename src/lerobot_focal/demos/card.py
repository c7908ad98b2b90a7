"""The Hub dataset card of a recording: LeRobot's card, filled with what the recording is.

`lerobot-focal-record-sim --push-to-hub` passes these fields to LeRobot's `LeRobotDataset.push_to_hub`
(its `card_kwargs`), which renders LeRobot's own template with them; nothing of LeRobot's card is lost.
"""

from lerobot_focal.constants import PAPER_CITATION, TASK_IDS
from lerobot_focal.demos.recorder import RecordingSpec
from lerobot_focal.envs.configuration_aloha_rgbd import SCENES


def dataset_card_fields(spec: RecordingSpec, episodes: int) -> dict[str, object]:
    """`push_to_hub` keyword arguments (tags, description, paper, citation) for a recording of `spec`."""
    cameras = ", ".join(
        f"`observation.images.{cam}` and `observation.images.{cam}_depth`" for cam in spec.cameras
    )
    description = "\n".join(
        [
            f"{episodes} scripted demonstrations of ALOHA's {TASK_IDS[spec.task]} in simulation (MuJoCo, "
            f"gym-aloha's model), recorded in the **`{spec.scene}`** scene of the `aloha_rgbd` env from the "
            "lerobot-focal plugin, for RGB-D imitation learning (the Focal-CVAE policy, `focal_cvae`).",
            "",
            f"- Scene: `{spec.scene}`"
            + (
                f" at severity {spec.severity:g} (0: normal, 1: the full scene)"
                if spec.severity != 1.0
                else ""
            )
            + f", one of {', '.join(f'`{s}`' for s in SCENES)}. Scenes change appearance "
            "only (light, materials, fog); geometry, and so depth, are the same in all of them except "
            "`depth_noise`, which corrupts depth.",
            f"- Cameras: {cameras}, {spec.height} x {spec.width} pixels, colour and depth rendered from one "
            "viewpoint (perfectly aligned).",
            "- Depth unit: **millimetres**. Frames were recorded as uint16 mm, 0 = no measurement (as LeRobot's "
            "RealSense driver records depth), stored as LeRobot depth videos (`info.is_depth_map: true`, "
            "12-bit quantised) and read back by LeRobotDataset as float mm.",
            "- `observation.state` and `observation.velocity`: the 14 joint positions and velocities of the two "
            "arms; `action`: the 14 joint targets of the scripted policy, at 50 Hz.",
            f"- Seeds: the first {episodes} seeds from {spec.seed} whose scripted demo succeeds.",
        ]
    )
    return {
        "tags": ["aloha", "simulation", "rgbd", "depth", spec.task, spec.scene, "lerobot-focal"],
        "dataset_description": description,
        "paper": "Shen, Huang, Song: Efficient Bi-manipulation using RGBD Multi-model Fusion based on "
        "Attention Mechanism (2025)",
        "citation_bibtex": f"```bibtex\n{PAPER_CITATION}\n```",
    }
