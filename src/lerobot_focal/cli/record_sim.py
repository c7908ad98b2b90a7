r"""`lerobot-focal-record-sim`: scripted RGB-D ALOHA demonstrations written as a LeRobotDataset v3.

Example (50 transfer-cube episodes, top camera, RGB + depth at 120x160, two processes):

    lerobot-focal-record-sim --task transfer_cube --scene normal --num-episodes 50 \
        --cameras top --height 120 --width 160 --root data/aloha_transfer_cube_normal --num-workers 2

Killed at any moment, the same command continues after the last complete episode; with a larger
`--num-episodes` it extends a finished recording. Only episodes whose scripted demo reaches reward 4 are
kept; episode k is the k-th successful seed counting from `--seed`, whatever `--num-workers` is.

Train on the result (the repo id only names it; nothing is downloaded):

    lerobot-train --dataset.repo_id=local/aloha_transfer_cube_normal \
        --dataset.root=data/aloha_transfer_cube_normal --policy.type=focal_cvae ...
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from lerobot_focal.video_backend import quiet_dataset_writing, video_backend

quiet_dataset_writing()  # before `datasets` and the encoder load, in this process and the workers

from lerobot_focal.constants import TASK_IDS, task_name  # noqa: E402
from lerobot_focal.envs.configuration_aloha_rgbd import CAMERAS, SCENES  # noqa: E402
from lerobot_focal.errors import UserError, missing_sim_extra  # noqa: E402

HUB_PATTERNS = ["meta/*", "data/*", "videos/*"]  # the dataset itself, not the recorder's staging area

logger = logging.getLogger("lerobot_focal.record_sim")


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < 1:
            raise argparse.ArgumentTypeError(f"`{name}` must be a positive integer. Got {text!r}.")
        return value

    return parse


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"`--seed` must be a non-negative integer. Got {text!r}.")
    return value


def _severity(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(
            f"`--severity` must be a number in [0, 1] (0: normal, 1: the scene as named). Got {text!r}."
        )
    return value


def _task(text: str) -> str:
    """A short task name or its gym id -> the short name."""
    try:
        return task_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"`--task`: {error}") from None


def _choice(name: str, choices: tuple[str, ...]):
    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"`{name}` must be one of {list(choices)}. Got {text!r}.")
        return text

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lerobot-focal-record-sim",
        description="Record scripted RGB-D ALOHA sim demonstrations as a LeRobotDataset v3 (resumable).",
    )
    parser.add_argument(
        "--task",
        required=True,
        type=_task,
        help="|".join(f"{name} ({gym_id})" for name, gym_id in TASK_IDS.items()),
    )
    parser.add_argument("--scene", default="normal", type=_choice("--scene", SCENES), help="|".join(SCENES))
    parser.add_argument(
        "--severity",
        type=_severity,
        default=1.0,
        help="the scene's strength in [0, 1]: 0 renders normal, 1 the scene as named (default)",
    )
    parser.add_argument("--num-episodes", type=_positive_int("--num-episodes"), default=50)
    parser.add_argument(
        "--cameras",
        nargs="+",
        default=["top"],
        type=_choice("--cameras", CAMERAS),
        help="cameras to record, each as RGB and depth: " + " ".join(CAMERAS),
    )
    parser.add_argument("--height", type=_positive_int("--height"), default=120)
    parser.add_argument("--width", type=_positive_int("--width"), default=160)
    parser.add_argument("--root", type=Path, required=True, help="dataset directory (created, or resumed)")
    parser.add_argument("--repo-id", default=None, help="USER/NAME; default local/aloha_<task>_<scene>")
    parser.add_argument("--push-to-hub", action="store_true", help="upload to the Hub as --repo-id when done")
    parser.add_argument("--num-workers", type=_positive_int("--num-workers"), default=1)
    parser.add_argument("--seed", type=_non_negative_int, default=0, help="first seed tried")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if (missing := missing_sim_extra(parser.prog)) is not None:
        parser.error(missing)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", force=True)
    repo_id = args.repo_id or f"local/aloha_{args.task}_{args.scene}"
    if repo_id.count("/") != 1 or not all(repo_id.split("/")):
        parser.error(f"`--repo-id` must look like USER/NAME. Got {repo_id!r}.")
    if args.push_to_hub and args.repo_id is None:
        parser.error("`--push-to-hub` needs `--repo-id USER/NAME`.")

    # Heavy imports after the arguments are known to be valid: `--help` and typos answer at once.
    import datasets
    from tqdm import tqdm

    from lerobot_focal.demos.recorder import RecordingSpec
    from lerobot_focal.demos.session import Progress, record_dataset

    datasets.disable_progress_bars()  # in case `datasets` was imported before the variable was set
    spec = RecordingSpec(
        task=args.task,
        scene=args.scene,
        severity=args.severity,
        cameras=tuple(args.cameras),
        height=args.height,
        width=args.width,
        seed=args.seed,
    )
    bars: dict[str, tqdm] = {}

    def on_progress(progress: Progress) -> None:
        postfix = f"scripted successes {progress.seeds_succeeded}/{progress.seeds_screened} seeds"
        if progress.phase == "screening":
            if "screening" not in bars:
                bars["screening"] = tqdm(desc="screening seeds", unit="seed", dynamic_ncols=True)
            bar = bars["screening"]
            bar.update(progress.seeds_screened - bar.n)
        else:
            if "recording" not in bars:
                if "screening" in bars:
                    bars["screening"].close()
                # Episodes of an earlier run are the bar's starting point, so the ETA counts this run only.
                bars["recording"] = tqdm(
                    total=progress.episodes_total,
                    initial=progress.episodes_done,
                    desc="episodes",
                    unit="episode",
                    dynamic_ncols=True,
                )
            bar = bars["recording"]
            bar.update(progress.episodes_done - bar.n)
        bar.set_postfix_str(postfix)

    try:
        result = record_dataset(
            spec,
            root=args.root,
            num_episodes=args.num_episodes,
            repo_id=repo_id,
            num_workers=args.num_workers,
            on_progress=on_progress,
        )
    except (UserError, ValueError) as error:  # our checks of the arguments against --root
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    finally:
        for bar in bars.values():
            bar.close()
    minutes = result.seconds / 60
    rate = result.episodes_recorded_now / minutes if result.episodes_recorded_now else 0.0
    logger.info(
        "%d episodes in %s (%d recorded now in %.1f min, %.2f episodes/min); scripted success %d/%d seeds.",
        result.num_episodes,
        result.root,
        result.episodes_recorded_now,
        minutes,
        rate,
        result.seeds_succeeded,
        result.seeds_screened,
    )
    if args.push_to_hub:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        try:
            from lerobot_focal.demos.card import dataset_card_fields

            dataset = LeRobotDataset(repo_id, root=args.root, video_backend=video_backend())
            card = dataset_card_fields(spec, dataset.meta.total_episodes)
            dataset.push_to_hub(allow_patterns=HUB_PATTERNS, **card)
        except OSError as error:  # network and Hub errors (requests' and huggingface_hub's are OSErrors)
            parser.exit(
                1,
                f"{parser.prog}: error: the dataset is complete in {args.root}, but pushing it to "
                f"{repo_id!r} failed: {error!r}. Run the same command again to retry the upload.\n",
            )
        logger.info("Pushed to https://huggingface.co/datasets/%s", repo_id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
