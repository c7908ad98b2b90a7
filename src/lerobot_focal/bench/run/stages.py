"""Stages that score what the runner's stages produced: the cost and attention measurements of each
contender's checkpoint, and the held-out action error of every saved checkpoint (the learning curves).

The runner (`bench.run.runner.Benchmark.plan`) plans the record, view, train and eval stages; these come after
them, and `lerobot-focal-bench` runs both lists.
"""

import json
from pathlib import Path

from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import Run
from lerobot_focal.bench.run.datasets import view_root
from lerobot_focal.bench.run.measure import attention_pair, measure_cost
from lerobot_focal.bench.run.offline import checkpoint_steps, offline_curve
from lerobot_focal.bench.run.runner import Benchmark
from lerobot_focal.bench.run.scheduler import Stage, update_json
from lerobot_focal.constants import TASK_IDS


def measurement_stages(bench: Benchmark, measurements_file: Path) -> list[Stage]:
    """Cost of each contender's normal-scene checkpoint (first task) and the Fig. 5 episodes."""

    def load() -> dict:
        return json.loads(measurements_file.read_text()) if measurements_file.exists() else {}

    def set_cost(contender: str, cost: dict) -> None:
        update_json(measurements_file, lambda data: data.setdefault("cost", {}).__setitem__(contender, cost))

    def add_attention(episodes: list[dict]) -> None:
        def add(data: dict) -> None:
            scenes = {e["scene"] for e in episodes}
            kept = [e for e in data.get("attention", []) if e["scene"] not in scenes]
            data["attention"] = [*kept, *episodes]

        update_json(measurements_file, add)

    stages = []
    first_task = bench.runs[0].task if bench.runs else None
    # One cost per contender, of its first normal-trained run (the first seed's).
    first_normal_run: dict[str, Run] = {}
    for r in bench.runs:
        if r.task == first_task and r.train_scene == "normal":
            first_normal_run.setdefault(r.contender, r)
    for run in first_normal_run.values():
        stages.append(
            Stage(
                f"measure/cost/{run.contender}",
                "measure",
                lambda run=run: run.contender in load().get("cost", {}),
                lambda log, run=run: set_cost(
                    run.contender, measure_cost(bench.checkpoint(run), bench.preset.batch_size)
                ),
                needs=[f"train/{run.label}/{run.task}"],
                rate_key="measure:cost",
            )
        )
    focal = next((r for r in bench.runs if r.contender == "focal_cvae" and r.train_scene == "normal"), None)
    if focal is not None:
        from lerobot_focal.envs.configuration_aloha_rgbd import AlohaRGBDEnvConfig

        p = bench.preset
        # The evaluation seeds, tried until a success and a failure are found (at least two tries).
        attention_seeds = range(100_000, 100_000 + max(2, p.eval_episodes))
        for scene in p.attention_scenes:
            env_config = AlohaRGBDEnvConfig(
                task=TASK_IDS[focal.task],
                scene=scene,
                observation_height=p.height,
                observation_width=p.width,
                episode_length=p.episode_length,
            )
            stages.append(
                Stage(
                    f"measure/attention/{scene}",
                    "measure",
                    # Done once this scene's pair was sought (an episode marked with its outcome).
                    lambda scene=scene: any(
                        e.get("scene") == scene and "outcome" in e for e in load().get("attention", [])
                    ),
                    lambda log, cfg=env_config: add_attention(
                        attention_pair(bench.checkpoint(focal), cfg, attention_seeds)
                    ),
                    needs=[f"train/{focal.label}/{focal.task}"],
                    rate_key="measure:attention",
                )
            )
    return stages


def offline_stages(bench: Benchmark, offline_file: Path, shift_file: Path) -> list[Stage]:
    """`offline/<label>/<task>`: the held-out action L1 of every saved checkpoint of each run, and with
    `preset.shifted_heldout_every` `offline-shift/<label>/<task>/<scene>`: the same on held-out demos of
    each other evaluation scene of the run, at its checkpoints every that many steps.

    `offline_file` holds {task: {label: curve}}, `shift_file` {task: {label: {scene: curve}}}; a stage is
    done when its curve covers every checkpoint step on disk that it scores, so checkpoints added by a
    resumed or extended training are scored on the next invocation (only those: the steps already in the
    file keep their values).
    """
    every = bench.preset.shifted_heldout_every

    def stage(run: Run, scene: str | None) -> Stage:
        file, keys = (
            (offline_file, [run.task, run.label])
            if scene is None
            else (shift_file, [run.task, run.label, scene])
        )
        step_every = None if scene is None else every
        contender = get_contender(run.contender)
        dataset = view_root(bench.heldout_recording(run.task, scene or run.train_scene), contender.view)

        def load() -> dict:
            return json.loads(file.read_text()) if file.exists() else {}

        def scored() -> dict | None:
            entry = load()
            for key in keys:
                entry = entry.get(key, {})
            return entry or None

        def done() -> bool:
            steps = [step for step, _ in checkpoint_steps(bench.train_dir(run), step_every)]
            entry = scored()
            if not steps or entry is None or entry["steps"] != steps:
                return False
            # A curve scored before the RGB-blanked figure existed gets it on the next invocation.
            return scene is not None or None not in entry.get("action_l1_rgb_blanked", [None])

        def ready() -> bool:
            has_checkpoints = bool(checkpoint_steps(bench.train_dir(run), step_every))
            return has_checkpoints and (dataset / "meta" / "info.json").exists()

        def score(log: Path) -> None:
            reads_depth = contender.view == "depth_rgb" or (
                contender.policy_type == "focal_cvae" and contender.use_depth
            )
            curve = offline_curve(
                bench.train_dir(run),
                dataset,
                reads_depth=reads_depth,
                # In the other scenes colour is what changes; blanking it there repeats the training
                # scene's figure (same frames, same depth).
                rgb_blanked=scene is None,
                max_frames=bench.preset.offline_frames,
                scored=scored(),  # checkpoints scored in an earlier invocation
                every=step_every,
                # Where the preset trains: a GPU preset scores on its GPU, not on the cores its
                # evaluations use.
                device=bench.preset.device,
            )
            log.parent.mkdir(parents=True, exist_ok=True)
            with log.open("a") as out:
                out.write(f"held-out action L1 on {dataset}: {json.dumps(curve)}\n")

            def store(data: dict) -> None:  # under the file's lock: another process may score too
                entry = data
                for key in keys[:-1]:
                    entry = entry.setdefault(key, {})
                entry[keys[-1]] = curve

            update_json(file, store)

        name = (
            f"offline/{run.label}/{run.task}"
            if scene is None
            else f"offline-shift/{run.label}/{run.task}/{scene}"
        )
        return Stage(
            name,
            "measure",
            done,
            score,
            needs=[f"train/{run.label}/{run.task}", *bench.heldout_needs(run, scene)],
            ready=ready,
            # Checkpoints it scores once training is done.
            rate_key=f"{name.partition('/')[0]}:{run.contender}",
            units=bench.preset.train_steps(run)
            // (step_every or max(1, bench.preset.steps // bench.preset.curve_points)),
        )

    stages = [stage(run, None) for run in bench.runs]
    if every:
        stages += [stage(run, scene) for run in bench.runs for scene in bench.shifted_scenes(run)]
    return stages
