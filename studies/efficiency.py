r"""Cost of Focal-CVAE vs LeRobot's ACT (paper Table 7): parameters, inference FLOPs, CPU latency.

One run builds every contender on the same inputs and prints one table per camera count, with ratios
against "ACT + depth" (LeRobot ACT fed depth as a second 3-channel stream per camera, the paper's
"baseline + depth"):

    python studies/efficiency.py                          # 480x640, 1 and 3 RGB-D cameras
    python studies/efficiency.py --height 120 --width 160 --cameras 1 --repeats 5
    python studies/efficiency.py --preset cpu --train-step --cameras 1 --sizes 120x160 480x640

`--preset` builds every contender with that benchmark preset's widths and focal_cvae settings (loss,
saliency sites, depth path: `lerobot_focal.bench.contenders`), at its image size unless --sizes (or
--height/--width) are given; without it, LeRobot's ACT defaults and FocalCVAEConfig's defaults.
`--train-step` adds the median forward + backward + AdamW step at the training batch size; with
`--dtype bf16 bf16+fused` that step is also timed under bf16 autocast and with torch's fused AdamW,
interleaved with fp32, each with its ratio to fp32.

Trained checkpoints instead, side by side in one run (the bench's Table 7 measurement for checkpoints
that several benchmark runs left behind), with ratios against the one named `--reference`:

    python studies/efficiency.py --train-step --reference act_depth --checkpoints \
        act=<work>/train/act@background_color/AlohaTransferCube-v0/checkpoints/008000/pretrained_model \
        act_depth=<...>/act_depth/... focal_cvae=<...>/focal_cvae@background_color/...

How each number is taken: `lerobot_focal.bench.run.cost` (FLOPs from torch.utils.flop_counter plus our
grid_sample formula, median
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

from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import PRESETS, get_preset
from lerobot_focal.bench.run.cost import AUTOCAST_DTYPES, FUSED, inference_cost, train_step_times
from lerobot_focal.bench.run.measure import load_checkpoint
from lerobot_focal.policy.act_trainable_norm.configuration_act_trainable_norm import ACTTrainableNormConfig
from lerobot_focal.policy.act_trainable_norm.modeling_act_trainable_norm import ACTTrainableNormPolicy
from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy

CAMERA_NAMES = ("top", "left_wrist", "right_wrist", "front")
STATE_DIM = 14


@dataclass
class BuiltPolicy:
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


def build_contenders(
    cameras: int, height: int, width: int, act_fields: dict, focal_fields: dict, act_policy: str = "act"
) -> list[BuiltPolicy]:
    """ACT (RGB), ACT + depth (depth as a 3-channel stream) and focal_cvae on the same frames; `act_policy`
    "act_trainable_norm" builds both ACTs with focal_cvae's trunk norm (the benchmark's equal trunks)."""
    config_class, policy_class = (
        (ACTConfig, ACTPolicy) if act_policy == "act" else (ACTTrainableNormConfig, ACTTrainableNormPolicy)
    )
    output = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}

    def depth_3ch(cam):
        return {f"observation.images.{cam}_depth": PolicyFeature(FeatureType.VISUAL, (3, height, width))}

    def depth_1ch(cam):
        return {f"observation.images.{cam}_depth": PolicyFeature(FeatureType.VISUAL, (1, height, width))}

    contenders = []
    for name, depth in (("ACT (RGB)", lambda cam: {}), ("ACT + depth", depth_3ch)):
        config = config_class(**{"pretrained_backbone_weights": None, "device": "cpu", **act_fields})
        config.input_features = _features(cameras, height, width, depth)
        config.output_features = output
        contenders.append(BuiltPolicy(name, policy_class(config).eval()))

    focal = FocalCVAEConfig(**{"device": "cpu", **focal_fields})
    focal.input_features = _features(cameras, height, width, depth_1ch)
    focal.input_features["observation.velocity"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    focal.output_features = output
    contenders.append(BuiltPolicy("focal_cvae", FocalCVAEPolicy(focal).eval()))
    return contenders


def measure(
    contender: BuiltPolicy, repeats: int, train_batch: int | None, dtypes: tuple[str, ...] = ("fp32",)
) -> dict[str, float]:
    """Inference cost (fp32), and with `train_batch` the train step per precision: `train_step_s` for
    fp32 and `train_step_s_<dtype>` for the others, timed interleaved."""
    cost = inference_cost(contender.policy, repeats)
    if train_batch:
        steps = train_step_times(contender.policy, train_batch, dtypes=dtypes, repeats=max(1, repeats // 2))
        for dtype, seconds in steps.items():
            cost["train_step_s" if dtype == "fp32" else f"train_step_s_{dtype}"] = seconds
    return cost


def load_checkpoints(items: list[str]) -> list[BuiltPolicy]:
    """NAME=PATH items (PATH a `pretrained_model` folder) as contenders, loaded as lerobot-eval does."""
    contenders = []
    for item in items:
        name, sep, path = item.partition("=")
        if not (sep and name and Path(path, "config.json").is_file()):
            raise SystemExit(
                f"--checkpoints takes NAME=PATH items, PATH a pretrained_model folder with a config.json. "
                f"Got {item!r}."
            )
        contenders.append(BuiltPolicy(name, load_checkpoint(Path(path))[0].eval()))
    return contenders


def format_table(title: str, rows: dict[str, dict[str, float]], reference: str) -> str:
    ref = rows[reference]
    train = all("train_step_s" in r for r in rows.values())
    header = (
        f"| contender | params (M) | GFLOPs | latency (ms) | FLOPs vs {reference} | latency vs {reference} |"
    )
    lines = [
        f"### {title}",
        "",
        header + (f" train step (s) | train step vs {reference} |" if train else ""),
        "|---|---|---|---|---|---|" + ("---|---|" if train else ""),
    ]
    low = sorted(
        {k.removeprefix("train_step_s_") for r in rows.values() for k in r if k.startswith("train_step_s_")}
    )
    if train:
        for dtype in low:
            lines[2] += f" train step {dtype} (s) | {dtype} vs fp32 |"
            lines[3] += "---|---|"
    for name, r in rows.items():
        line = (
            f"| {name} | {r['params_m']:.1f} | {r['gflops']:.2f} | {r['latency_ms']:.0f} | "
            f"{r['gflops'] / ref['gflops']:.2f}x | {r['latency_ms'] / ref['latency_ms']:.2f}x |"
        )
        if train:
            line += f" {r['train_step_s']:.2f} | {r['train_step_s'] / ref['train_step_s']:.2f}x |"
            for dtype in low:
                seconds = r[f"train_step_s_{dtype}"]
                line += f" {seconds:.2f} | {seconds / r['train_step_s']:.2f}x |"
        lines.append(line)
    return "\n".join(lines)


def _parse_size(text: str) -> tuple[int, int]:
    height, sep, width = text.partition("x")
    if not (sep and height.isdigit() and width.isdigit()):
        raise SystemExit(f"--sizes takes HEIGHTxWIDTH values such as 120x160. Got {text!r}.")
    return int(height), int(width)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--preset", default=None, help=f"contender settings of this bench preset ({list(PRESETS)} or a file)"
    )
    parser.add_argument("--height", type=int, default=None, help="default 480, or the preset's")
    parser.add_argument("--width", type=int, default=None, help="default 640, or the preset's")
    parser.add_argument(
        "--sizes",
        nargs="+",
        default=None,
        metavar="HxW",
        help="several image sizes in one run, e.g. 120x160 480x640",
    )
    parser.add_argument(
        "--train-step", action="store_true", help="also time a training step at the preset's batch (or 8)"
    )
    parser.add_argument(
        "--cameras", type=int, nargs="+", default=[1, 3], choices=range(1, len(CAMERA_NAMES) + 1)
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per contender (median reported)")
    parser.add_argument(
        "--dtype",
        nargs="+",
        default=["fp32"],
        choices=[*AUTOCAST_DTYPES, *(d + FUSED for d in AUTOCAST_DTYPES)],
        help="variants of the train step beside fp32, timed interleaved (bf16: CPU autocast, as "
        "--policy.use_amp; +fused: torch's fused AdamW, the preset of focal_cvae and act_trainable_norm)",
    )
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument(
        "--act-policy",
        choices=["act", "act_trainable_norm"],
        default="act",
        help="LeRobot's ACT as shipped, or with focal_cvae's trunk norm (the benchmark's equal trunks)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    parser.add_argument(
        "--focal-override",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a FocalCVAEConfig field, e.g. --focal-override depth_downsample=1 (JSON values)",
    )
    parser.add_argument(
        "--checkpoints",
        nargs="+",
        default=None,
        metavar="NAME=PATH",
        help="measure these trained checkpoints (pretrained_model folders) instead of fresh contenders",
    )
    parser.add_argument(
        "--reference", default=None, help="with --checkpoints: the NAME the ratios are taken against"
    )
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    overrides = {}
    for item in args.focal_override:
        field, _, value = item.partition("=")
        overrides[field] = json.loads(value)

    preset = get_preset(args.preset) if args.preset else None
    if args.sizes:
        sizes = [_parse_size(size) for size in args.sizes]
    else:
        sizes = [
            (
                args.height or (preset.height if preset else 480),
                args.width or (preset.width if preset else 640),
            )
        ]
    act_fields, focal_fields = {}, {}
    if preset:  # the preset's device is where it trains; these timings are CPU ones
        act_fields = {**get_contender(args.act_policy).policy_fields(preset), "device": "cpu"}
        focal_fields = {**get_contender("focal_cvae").policy_fields(preset), "device": "cpu"}
    focal_fields.update(overrides)
    train_batch = (preset.batch_size if preset else 8) if args.train_step else None
    dtypes = tuple(dict.fromkeys(["fp32", *args.dtype]))  # fp32 always: the ratios' reference
    results = {}
    print(
        f"CPU threads: {torch.get_num_threads()}, torch {torch.__version__}, inference at batch 1, "
        f"settings: {f'preset {preset.name}' if preset else 'defaults'}"
        + (f", train step at batch {train_batch}" if train_batch else "")
    )
    tables = []
    if args.checkpoints:
        contenders = load_checkpoints(args.checkpoints)
        names = [c.name for c in contenders]
        reference = args.reference or names[0]
        if reference not in names:
            raise SystemExit(f"--reference must be one of the checkpoint names {names}. Got {reference!r}.")
        rows = {c.name: measure(c, args.repeats, train_batch, dtypes) for c in contenders}
        for name, row in rows.items():
            print(f"  {name}: {row}", flush=True)
        results["checkpoints"] = rows
        tables.append(format_table("Trained checkpoints", rows, reference))
        sizes = []  # the checkpoints fix their own input size
    for height, width in sizes:
        for cameras in args.cameras:
            rows = {}
            for contender in build_contenders(
                cameras, height, width, act_fields, focal_fields, args.act_policy
            ):
                rows[contender.name] = measure(contender, args.repeats, train_batch, dtypes)
                print(
                    f"  {height}x{width}, {cameras} camera(s), {contender.name}: {rows[contender.name]}",
                    flush=True,
                )
            results[f"{height}x{width}/{cameras}_cameras"] = rows
            tables.append(format_table(f"{cameras} RGB-D camera(s), {height}x{width}", rows, "ACT + depth"))
    print("\n\n".join(["", *tables, ""]))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
