"""Cost of Focal-CVAE vs LeRobot's ACT (paper Table 7): parameters, inference FLOPs, CPU latency.

One run builds every contender on the same inputs and prints one table per camera count, with ratios
against "ACT + depth" (LeRobot ACT fed depth as a second 3-channel stream per camera, the paper's
"baseline + depth"):

    python benchmarks/efficiency.py                          # 480x640, 1 and 3 RGB-D cameras
    python benchmarks/efficiency.py --height 120 --width 160 --cameras 1 --repeats 5

How each number is taken: `lerobot_focal.bench.efficiency` (FLOPs from torch.utils.flop_counter, median
latency of `predict_action_chunk` at batch 1 on the CPU after a warm-up call). Inputs are random tensors
of the policies' feature shapes; the cost does not depend on their values.
"""

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy

from lerobot_focal.bench.efficiency import inference_cost
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy

CAMERA_NAMES = ("top", "left_wrist", "right_wrist", "front")
STATE_DIM = 14


@dataclass
class Contender:
    name: str
    policy: torch.nn.Module


def _features(cameras: int, height: int, width: int, depth: Callable[[str], dict[str, PolicyFeature]]):
    features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
    }
    for cam in CAMERA_NAMES[:cameras]:
        features[f"observation.images.{cam}"] = PolicyFeature(FeatureType.VISUAL, (3, height, width))
        features.update(depth(cam))
    return features


def build_contenders(cameras: int, height: int, width: int, focal_overrides: dict) -> list[Contender]:
    """ACT (RGB), ACT + depth (depth as a 3-channel stream) and focal_cvae on the same frames."""
    output = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}

    def depth_3ch(cam):
        return {f"observation.images.{cam}_depth": PolicyFeature(FeatureType.VISUAL, (3, height, width))}

    def depth_1ch(cam):
        return {f"observation.images.{cam}_depth": PolicyFeature(FeatureType.VISUAL, (1, height, width))}

    contenders = []
    for name, depth in (("ACT (RGB)", lambda cam: {}), ("ACT + depth", depth_3ch)):
        config = ACTConfig(pretrained_backbone_weights=None, device="cpu")
        config.input_features = _features(cameras, height, width, depth)
        config.output_features = output
        contenders.append(Contender(name, ACTPolicy(config).eval()))

    focal = FocalCVAEConfig(device="cpu", **focal_overrides)
    focal.input_features = _features(cameras, height, width, depth_1ch)
    focal.input_features["observation.velocity"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    focal.output_features = output
    contenders.append(Contender("focal_cvae", FocalCVAEPolicy(focal).eval()))
    return contenders


def measure(contender: Contender, repeats: int) -> dict[str, float]:
    return inference_cost(contender.policy, repeats)


def format_table(title: str, rows: dict[str, dict[str, float]], reference: str) -> str:
    ref = rows[reference]
    lines = [
        f"### {title}",
        "",
        "| contender | params (M) | GFLOPs | latency (ms) | FLOPs vs ACT + depth | latency vs ACT + depth |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['params_m']:.1f} | {r['gflops']:.1f} | {r['latency_ms']:.0f} | "
            f"{r['gflops'] / ref['gflops']:.2f}x | {r['latency_ms'] / ref['latency_ms']:.2f}x |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument(
        "--cameras", type=int, nargs="+", default=[1, 3], choices=range(1, len(CAMERA_NAMES) + 1)
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per contender (median reported)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    parser.add_argument(
        "--focal-override",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a FocalCVAEConfig field, e.g. --focal-override depth_downsample=1 (JSON values)",
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    overrides = {}
    for item in args.focal_override:
        field, _, value = item.partition("=")
        overrides[field] = json.loads(value)

    results = {}
    print(
        f"CPU threads: {torch.get_num_threads()}, torch {torch.__version__}, batch 1, {args.height}x{args.width}"
    )
    for cameras in args.cameras:
        rows = {}
        for contender in build_contenders(cameras, args.height, args.width, overrides):
            rows[contender.name] = measure(contender, args.repeats)
            print(f"  measured {contender.name} with {cameras} camera(s): {rows[contender.name]}", flush=True)
        results[f"{cameras}_cameras"] = rows
        print()
        print(format_table(f"{cameras} RGB-D camera(s), {args.height}x{args.width}", rows, "ACT + depth"))
        print()
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
