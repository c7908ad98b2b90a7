"""Resumable stages of a benchmark: record -> views -> lerobot-train -> lerobot-eval -> measurements.

Each (task, training scene) also gets a held-out recording (`record-heldout/...`, `preset.heldout_demos`
episodes from seed `preset.heldout_seed`) and its views, which the offline stages
(`lerobot_focal.bench.run.stages.offline_stages`) score every saved checkpoint on; with
`preset.shifted_heldout_every`, so does each other evaluation scene of a run (the same seeds re-recorded
under that scene's light).

Every stage knows whether it is done from what it left on disk (a finished dataset, a checkpoint at the
preset's step count, an `eval_info.json`), so a killed benchmark started again with the same arguments
skips finished stages, resumes an interrupted `lerobot-train` from its last checkpoint, and re-runs only the
stage that was cut. A stage that fails is recorded with its log and the benchmark goes on with the stages
that do not depend on it.
"""

import json
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from lerobot_focal.bench.contenders import get_contender
from lerobot_focal.bench.presets import BenchPreset, Run
from lerobot_focal.bench.provenance import run_provenance, write_provenance, write_training_provenance
from lerobot_focal.bench.run.datasets import ensure_view, repo_id_for, view_root
from lerobot_focal.bench.run.forkserver import run_forked
from lerobot_focal.bench.run.scheduler import (
    Scheduler,
    Stage,
    StageError,
    update_json,
)
from lerobot_focal.bench.workdir import write_eval_env
from lerobot_focal.constants import TASK_IDS
from lerobot_focal.cpu_features import cpu_description, emulates_bf16
from lerobot_focal.errors import UserError
from lerobot_focal.video_backend import video_backend_flag

logger = logging.getLogger(__name__)
BIN = Path(sys.executable).parent


def console_script(name: str) -> str:
    """The path of the console script `name`: the one beside this interpreter (its virtualenv), else the
    one on PATH (a wheel set installed with `pip install --target` puts its scripts in a folder of their
    own, which `dev/gpu_window/gpu_window.sh` puts on PATH).

    Raises:
        StageError: neither place has it.
    """
    beside = BIN / name
    if beside.exists():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        raise StageError(
            f"No `{name}` beside {sys.executable} nor on PATH: install the project with its bench extra "
            "(`pip install -e '.[bench]'`), or put an installed wheel set's bin folders on PATH."
        )
    return found


# {lerobot-eval arguments but the output folder: the finished folder of those rollouts}.
EVAL_INDEX_FILE = "eval-index.json"


def run_logged(cmd: list[str], log: Path) -> None:
    """Run `cmd` with its output appended to `log`; raise StageError naming the log on failure.

    With `LEROBOT_FOCAL_FORK_SERVER=1` (the tests), a console script of this environment runs from a fork
    of an interpreter that has imported LeRobot already (`lerobot_focal.bench.run.forkserver`)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, WANDB_MODE="disabled", HF_HUB_OFFLINE=os.environ.get("HF_HUB_OFFLINE", "1"))
    env.setdefault("MUJOCO_GL", "egl")
    with log.open("a") as out:
        out.write(f"\n$ {' '.join(cmd)}\n")
        out.flush()
        code = run_forked(cmd, log, env)
        if code is None:
            code = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, env=env).returncode
    if code:
        tail = "".join(log.read_text().splitlines(keepends=True)[-15:])
        raise StageError(f"exit code {code}; log {log}\n{tail}")


# lerobot-eval's --seed: episode i of every evaluation runs in environment seed EVAL_SEED + i.
EVAL_SEED = 100_000


def _checkpoint_step(checkpoint: Path) -> int | None:
    """The training step of a `<run>/checkpoints/<step>/pretrained_model` folder ("last" is read from
    its training state), None when neither tells."""
    folder = checkpoint.parent
    if folder.name.isdigit():
        return int(folder.name)
    state = folder / "training_state" / "training_step.json"
    return json.loads(state.read_text())["step"] if state.is_file() else None


class Benchmark(Scheduler):
    """Plans the stages of `preset` under `work_dir` (datasets, checkpoints, eval folders) as LeRobot
    commands; `Scheduler.execute` runs them."""

    def __init__(self, preset: BenchPreset, runs: list[Run], work_dir: Path):
        super().__init__(work_dir, name=preset.name)
        self.preset = preset
        self.runs = runs

    # Paths -------------------------------------------------------------------------------------------
    def recording(self, task: str, scene: str) -> Path:
        p = self.preset
        return self.work / "datasets" / f"aloha_{task}_{scene}_{p.num_demos}ep_{p.height}x{p.width}"

    def heldout_recording(self, task: str, scene: str) -> Path:
        """Demonstrations never trained on (seeds from `heldout_seed`), for the offline action error."""
        p = self.preset
        return (
            self.work / "datasets" / f"aloha_{task}_{scene}_heldout{p.heldout_demos}ep_{p.height}x{p.width}"
        )

    def train_dir(self, run: Run) -> Path:
        return self.work / "train" / run.label / TASK_IDS[run.task]

    def checkpoint(self, run: Run) -> Path:
        """The checkpoint at the preset's budget (the curve's run trains beyond it), else the last one."""
        at_budget = self.train_dir(run) / "checkpoints" / f"{self.preset.steps:06d}" / "pretrained_model"
        if at_budget.is_dir():
            return at_budget
        return self.train_dir(run) / "checkpoints" / "last" / "pretrained_model"

    def eval_dir(self, run: Run, scene: str) -> Path:
        # <policy>/<task>/<scene>: the layout lerobot-focal-report reads.
        return self.work / "eval" / run.label / TASK_IDS[run.task] / scene

    # Stages ------------------------------------------------------------------------------------------
    def plan(self) -> list[Stage]:
        """Stages in run order (`BenchPreset.runs`: seed-major, so whole replicates finish first); a
        recording and its views come just before the first run that needs them."""
        stages: list[Stage] = []
        planned: set[str] = set()

        def add(stage: Stage) -> None:
            if stage.name not in planned:
                planned.add(stage.name)
                stages.append(stage)

        for run in self.runs:
            view = get_contender(run.contender).view
            for heldout in (False, True):
                add(self._record_stage(run.task, run.train_scene, heldout=heldout))
                if view != "rgbd":
                    add(self._view_stage(run.task, run.train_scene, view, heldout=heldout))
            if self.preset.shifted_heldout_every:
                for scene in self.shifted_scenes(run):
                    add(self._record_stage(run.task, scene, heldout=True))
                    if view != "rgbd":
                        add(self._view_stage(run.task, scene, view, heldout=True))
            add(self._train_stage(run))
            for step in self.preset.curve_steps(run):
                add(self._curve_stage(run, step))
            for scene in run.eval_scenes:
                add(self._eval_stage(run, scene))
                for step in self.preset.eval_steps_in(run, scene)[:-1]:  # those before the budget's
                    add(self._checkpoint_eval_stage(run, scene, step))
            for scene in self.robustness_scenes(run):
                for severity in self.preset.robustness_severities:
                    add(self._severity_eval_stage(run, scene, severity))
        return stages

    @staticmethod
    def _record_name(task: str, scene: str, heldout: bool) -> str:
        return f"record{'-heldout' if heldout else ''}/{task}/{scene}"

    def _record_stage(self, task: str, scene: str, *, heldout: bool = False) -> Stage:
        """The training demonstrations (seeds from 0), or with `heldout` the held-out ones."""
        p = self.preset
        root = self.heldout_recording(task, scene) if heldout else self.recording(task, scene)
        episodes, seed = (p.heldout_demos, p.heldout_seed) if heldout else (p.num_demos, 0)
        marker = root / "meta" / "info.json"

        def done() -> bool:
            if not marker.exists():
                return False
            return json.loads(marker.read_text()).get("total_episodes", 0) >= episodes

        def run(log: Path) -> None:
            run_logged(
                [
                    console_script("lerobot-focal-record-sim"),
                    "--task",
                    task,
                    "--scene",
                    scene,
                    "--num-episodes",
                    str(episodes),
                    "--seed",
                    str(seed),
                    "--cameras",
                    "top",
                    "--height",
                    str(p.height),
                    "--width",
                    str(p.width),
                    "--root",
                    str(root),
                    "--num-workers",
                    str(p.record_workers),
                ],
                log,
            )

        return Stage(
            self._record_name(task, scene, heldout), "record", done, run, rate_key="record", units=episodes
        )

    @staticmethod
    def _view_name(task: str, scene: str, view: str, heldout: bool) -> str:
        return f"view{'-heldout' if heldout else ''}/{task}/{scene}/{view}"

    def _view_stage(self, task: str, scene: str, view: str, *, heldout: bool = False) -> Stage:
        root = self.heldout_recording(task, scene) if heldout else self.recording(task, scene)
        return Stage(
            self._view_name(task, scene, view, heldout),
            "view",
            lambda: (view_root(root, view) / "meta" / "info.json").exists(),
            lambda log: ensure_view(root, view),
            needs=[self._record_name(task, scene, heldout)],
            rate_key=f"view:{view}",
            units=self.preset.heldout_demos if heldout else self.preset.num_demos,
        )

    def heldout_needs(self, run: Run, scene: str | None = None) -> list[str]:
        """The stages that make the held-out data `run`'s contender reads (recording, and its view), in
        its training scene or in `scene`."""
        view = get_contender(run.contender).view
        scene = scene or run.train_scene
        needs = [self._record_name(run.task, scene, True)]
        if view != "rgbd":
            needs.append(self._view_name(run.task, scene, view, True))
        return needs

    @staticmethod
    def shifted_scenes(run: Run) -> list[str]:
        """The evaluation scenes of `run` other than its training scene: where its held-out error is also
        measured (`BenchPreset.shifted_heldout_every`)."""
        return [scene for scene in run.eval_scenes if scene != run.train_scene]

    def _train_stage(self, run: Run) -> Stage:
        contender = get_contender(run.contender)
        p = self.preset
        steps = p.train_steps(run)
        out = self.train_dir(run)
        step_file = out / "checkpoints" / "last" / "training_state" / "training_step.json"
        dataset = view_root(self.recording(run.task, run.train_scene), contender.view)
        needs = [f"record/{run.task}/{run.train_scene}"]
        if contender.view != "rgbd":
            needs.append(f"view/{run.task}/{run.train_scene}/{contender.view}")

        def trained_steps() -> int:
            return json.loads(step_file.read_text())["step"] if step_file.exists() else 0

        def run_train(log: Path) -> None:
            # What this run learns from and how: the report compares only runs with equal records, also
            # while this one trains.
            record = run_provenance(p, dataset, recording=self.recording(run.task, run.train_scene))
            write_training_provenance(out, record)
            if out.exists() and trained_steps() > 0:
                config = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
                # --steps lets a preset with a larger budget extend a finished run; --output_dir keeps
                # a moved or renamed work dir writing its checkpoints where they are now.
                cmd = [
                    console_script("lerobot-train"),
                    f"--config_path={config}",
                    "--resume=true",
                    f"--steps={steps}",
                    f"--output_dir={out}",
                    video_backend_flag(),
                ]
            else:
                if out.exists():  # an attempt that died before its first checkpoint: keep it for its log
                    out.rename(out.with_name(f"{out.name}.failed-{int(time.time())}"))
                cmd = [
                    console_script("lerobot-train"),
                    f"--dataset.repo_id={repo_id_for(dataset)}",
                    f"--dataset.root={dataset}",
                    video_backend_flag(),
                    f"--output_dir={out}",
                    f"--steps={steps}",
                    f"--batch_size={p.batch_size}",
                    f"--num_workers={p.num_workers}",
                    # Checkpoints at curve_points steps: the points of the held-out learning curve.
                    f"--save_freq={max(1, p.steps // p.curve_points)}",
                    f"--log_freq={max(1, min(200, p.steps // 20))}",
                    f"--seed={run.seed}",
                    "--wandb.enable=false",
                    *contender.train_flags(p),
                ]
            run_logged(cmd, log)
            if trained_steps() < steps:
                raise StageError(f"lerobot-train stopped at step {trained_steps()} of {steps}; log {log}")
            write_provenance(out, record)

        return Stage(
            f"train/{run.label}/{run.task}",
            "train",
            lambda: trained_steps() >= steps,
            run_train,
            needs,
            rate_key=f"train:{run.contender}",
            units=steps,
            progress=trained_steps,
        )

    def curve_dir(self, run: Run, step: int) -> Path:
        # <step>/<policy>/<task>/normal: the report's layout under one folder per checkpoint step.
        return self.work / "curve" / f"{step:06d}" / run.label / TASK_IDS[run.task] / "normal"

    def _eval_stage(self, run: Run, scene: str) -> Stage:
        out = self.eval_dir(run, scene)
        return Stage(
            f"eval/{run.label}/{run.task}/{scene}",
            "eval",
            lambda: (out / "eval_info.json").exists(),
            lambda log: self._lerobot_eval(
                self.checkpoint(run), run, scene, out, self.preset.eval_episodes, log
            ),
            needs=[f"train/{run.label}/{run.task}"],
            rate_key=f"eval:{run.contender}",
            units=self.preset.eval_episodes,
        )

    def checkpoint_eval_dir(self, run: Run, scene: str, step: int) -> Path:
        # <step>/<policy>/<task>/<scene>: the report pools these with eval/<policy>/<task>/<scene>.
        return self.work / "eval-checkpoints" / f"{step:06d}" / run.label / TASK_IDS[run.task] / scene

    def _checkpoint_eval_stage(self, run: Run, scene: str, step: int) -> Stage:
        """Rollouts of `run`'s checkpoint at `step` (one of the preset's `eval_steps` before the budget)
        in `scene`, on the same environment seeds as the budget checkpoint's."""
        out = self.checkpoint_eval_dir(run, scene, step)
        checkpoint = self.train_dir(run) / "checkpoints" / f"{step:06d}" / "pretrained_model"
        return Stage(
            f"eval/{run.label}/{run.task}/{scene}/{step}",
            "eval",
            lambda: (out / "eval_info.json").exists(),
            lambda log: self._lerobot_eval(checkpoint, run, scene, out, self.preset.eval_episodes, log),
            needs=[f"train/{run.label}/{run.task}"],
            rate_key=f"eval:{run.contender}",
            units=self.preset.eval_episodes,
        )

    @staticmethod
    def robustness_scenes(run: Run) -> list[str]:
        """The scenes of `run`'s robustness curve: its other evaluation scenes, for a normal-trained run."""
        return [s for s in run.eval_scenes if s != "normal"] if run.train_scene == "normal" else []

    def severity_eval_dir(self, run: Run, scene: str, severity: float) -> Path:
        # <severity>/<policy>/<task>/<scene>: the report's layout under one folder per severity.
        return self.work / "eval-severity" / f"{severity:g}" / run.label / TASK_IDS[run.task] / scene

    def _severity_eval_stage(self, run: Run, scene: str, severity: float) -> Stage:
        """Rollouts of `run`'s budget checkpoint in `scene` at `severity`: one point of its robustness
        curve, on the same environment seeds as every other cell."""
        out = self.severity_eval_dir(run, scene, severity)
        return Stage(
            f"eval-severity/{run.label}/{run.task}/{scene}/{severity:g}",
            "eval",
            lambda: (out / "eval_info.json").exists(),
            lambda log: self._lerobot_eval(
                self.checkpoint(run), run, scene, out, self.preset.eval_episodes, log, severity=severity
            ),
            needs=[f"train/{run.label}/{run.task}"],
            rate_key=f"eval:{run.contender}",
            units=self.preset.eval_episodes,
        )

    def _curve_stage(self, run: Run, step: int) -> Stage:
        """Rollouts of the checkpoint at `step` in the normal scene: one point of the rollout curve that
        chooses the budget. Ready as soon as training has saved that checkpoint."""
        out = self.curve_dir(run, step)
        checkpoint = self.train_dir(run) / "checkpoints" / f"{step:06d}" / "pretrained_model"
        return Stage(
            f"curve/{run.label}/{run.task}/{step}",
            "eval",
            lambda: (out / "eval_info.json").exists(),
            lambda log: self._lerobot_eval(
                checkpoint, run, "normal", out, self.preset.rollout_curve_episodes, log
            ),
            needs=[f"train/{run.label}/{run.task}"],
            ready=(checkpoint / "config.json").exists,
            starts_early=True,
            rate_key=f"eval:{run.contender}",
            units=self.preset.rollout_curve_episodes,
        )

    def _lerobot_eval(
        self,
        checkpoint: Path,
        run: Run,
        scene: str,
        out: Path,
        episodes: int,
        log: Path,
        *,
        severity: float = 1.0,
    ) -> None:
        """`lerobot-eval` of `checkpoint` in `scene` into `out`, through a `.partial` folder, so a folder
        holding eval_info.json is always a finished evaluation."""
        p = self.preset
        contender = get_contender(run.contender)
        partial = out.with_name(f"{out.name}.partial")
        if partial.exists():
            partial.rename(out.with_name(f"{out.name}.failed-{int(time.time())}"))
        cmd = [
            console_script("lerobot-eval"),
            f"--policy.path={checkpoint.resolve()}",
            f"--policy.device={p.device}",
            # Rollouts run in full precision whatever the training used: at batch 1 autocast only adds
            # casts (docs/benchmarks/efficiency).
            "--policy.use_amp=false",
            "--env.type=aloha_rgbd",
            f"--env.task={TASK_IDS[run.task]}",
            f"--env.scene={scene}",
            *([] if severity == 1.0 else [f"--env.severity={severity}"]),
            f"--env.observation_height={p.height}",
            f"--env.observation_width={p.width}",
            f"--env.episode_length={p.episode_length}",
            f"--env.depth_as_rgb={str(contender.view == 'depth_rgb').lower()}",
            f"--eval.n_episodes={episodes}",
            f"--eval.batch_size={min(p.eval_batch_size, episodes)}",
            f"--eval.use_async_envs={str(p.eval_async_envs).lower()}",
            f"--output_dir={partial}",
            f"--seed={EVAL_SEED}",  # evaluation seeds differ from the demos' (0, 1, 2, ...)
        ]
        # A rollout-curve point and a primary cell can ask for the same rollouts (one checkpoint, scene,
        # episode count and seed): the second takes a copy of the first's instead of running them again.
        # The weights file's size and time tell a checkpoint saved again (a run retrained) from the one
        # the earlier rollouts used.
        weights = checkpoint / "model.safetensors"
        stamp = f"{(st := weights.stat()).st_size}@{st.st_mtime_ns}" if weights.exists() else None
        rollouts = " ".join(arg for arg in cmd[1:] if not arg.startswith("--output_dir="))
        rollouts += f" weights={stamp}"
        index = self.work / EVAL_INDEX_FILE
        done = json.loads(index.read_text()).get(rollouts) if stamp and index.exists() else None
        if done is not None and (Path(done) / "eval_info.json").exists():
            shutil.copytree(done, partial)
            log.parent.mkdir(parents=True, exist_ok=True)
            with log.open("a") as file:
                file.write(f"\nthe same rollouts as {done}: copied\n")
        else:
            run_logged(cmd, log)
        if not (partial / "eval_info.json").exists():
            raise StageError(f"lerobot-eval wrote no eval_info.json; log {log}")
        # The folder's labels (checked by the report), the checkpoint's step and every episode's
        # environment seed (lerobot-eval seeds episode i with --seed + i).
        write_eval_env(
            partial,
            TASK_IDS[run.task],
            scene,
            checkpoint=_checkpoint_step(checkpoint),
            env_seeds=[EVAL_SEED + i for i in range(episodes)],
        )
        partial.rename(out)
        update_json(index, lambda known: known.__setitem__(rollouts, str(out)))


def refuse_emulated_bf16(preset: BenchPreset, stages: list[Stage]) -> None:
    """Raise UserError before a bf16-autocast training (`preset.use_amp`) on a CPU that emulates bf16
    (`emulates_bf16`): those trainings would take many times as long as in fp32; `--fp32` is the way on."""
    if not emulates_bf16(preset.device, preset.use_amp):
        return
    training = [s.name for s in stages if s.kind == "train" and not s.done()]
    if training:
        raise UserError(
            f"preset {preset.name!r} trains with bf16 autocast (use_amp), but this CPU, {cpu_description()}, "
            "has no native bf16 (avx512_bf16 or amx_bf16): torch emulates it, and a training step is many "
            "times slower than in fp32 (docs/cost.md#training-in-bf16-with-fused-adamw). Pass --fp32 to "
            f"train these {len(training)} run(s) in fp32 (their provenance records it), or run on a CPU with "
            "native bf16."
        )
