"""Benchmark presets: what is recorded, trained and evaluated, at which size and budget.

Every contender of a preset gets the same demonstrations, steps, batch size, image size and transformer
widths; only the architecture differs. A run is one (task, training scene, contender); it is evaluated in
each of its evaluation scenes.
"""

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import yaml

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES

ABLATIONS = ("baseline", "baseline_mfa", "baseline_sat", "baseline_depth", "focal_cvae")


# The training seed of a run whose label names none (`lerobot-train --seed`: initial weights, batch order).
DEFAULT_SEED = 1000
SEED_TAG = "~seed"


@dataclass(frozen=True)
class RunId:
    """A run's identity: `contender` trained with `seed` on demos recorded in `train_scene`.

    Its one string form is `label`, the row name of the tables and the folder name of the work dir's
    stages; `parse` reads it back. The label is the contender, tagged with its training scene when not
    normal and with its seed when not DEFAULT_SEED: "focal_cvae", "focal_cvae@background_color",
    "focal_cvae~seed2000", "focal_cvae@background_color~seed2000".
    """

    contender: str
    train_scene: str = "normal"
    seed: int = DEFAULT_SEED

    def __post_init__(self):
        for name, value in (("contender", self.contender), ("train_scene", self.train_scene)):
            if not value or "@" in value or SEED_TAG in value:
                raise ValueError(
                    f"RunId: `{name}` must be a non-empty name without '@' or {SEED_TAG!r}. Got {value!r}."
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"RunId: `seed` must be a non-negative int. Got {self.seed!r}.")

    @property
    def label(self) -> str:
        label = self.contender if self.train_scene == "normal" else f"{self.contender}@{self.train_scene}"
        return label if self.seed == DEFAULT_SEED else f"{label}{SEED_TAG}{self.seed}"

    @classmethod
    def parse(cls, label: str) -> "RunId":
        """The RunId whose `label` is `label`.

        Raises:
            ValueError: `label` is not a run label: an empty contender or scene, a seed that is not a
                number, or a form `label` never writes ("x@normal", "x~seed1000" for the default seed).
        """
        rest, tag, seed = label.partition(SEED_TAG)
        contender, at, scene = rest.partition("@")
        if (at and not scene) or (tag and not seed.isdigit()):
            raise ValueError(_malformed(label))
        try:
            run_id = cls(contender, scene or "normal", int(seed) if tag else DEFAULT_SEED)
        except ValueError as error:
            raise ValueError(_malformed(label)) from error
        if run_id.label != label:
            raise ValueError(_malformed(label) + f" Its canonical form is {run_id.label!r}.")
        return run_id

    def without_seed(self) -> "RunId":
        """This run with the default seed: the identity its training seeds (its replicates) share."""
        return replace(self, seed=DEFAULT_SEED)


def _malformed(label: str) -> str:
    return (
        f"A run label must be `contender[@train_scene][{SEED_TAG}<N>]`, e.g. "
        f"'focal_cvae@background_color{SEED_TAG}2000'. Got {label!r}."
    )


@dataclass(frozen=True)
class Run:
    """One training: `contender` trained with `seed` on demos of `task` recorded in `train_scene`."""

    task: str
    train_scene: str
    contender: str
    eval_scenes: tuple[str, ...]
    seed: int = DEFAULT_SEED

    @property
    def id(self) -> RunId:
        """The run's identity, the same for every task."""
        return RunId(self.contender, self.train_scene, self.seed)

    @property
    def label(self) -> str:
        """Row name in the tables (`RunId.label`)."""
        return self.id.label


def contender_of(label: str) -> str:
    """The contender of a run label ("focal_cvae@background_color~seed2000" -> "focal_cvae")."""
    return RunId.parse(label).contender


def train_scene_of(label: str) -> str:
    """The training scene of a run label ("focal_cvae@background_color~seed2000" -> "background_color")."""
    return RunId.parse(label).train_scene


def seed_of(label: str) -> int:
    """The training seed of a run label (DEFAULT_SEED when it names none)."""
    return RunId.parse(label).seed


def same_demos_label(contender: str, label: str) -> str:
    """The label of `contender` trained on the same demonstrations, with the same seed, as run `label`
    ("x@scene~seed2" -> "contender@scene~seed2", "x" -> "contender")."""
    return replace(RunId.parse(label), contender=contender).label


@dataclass(frozen=True)
class Comparison:
    """A pre-registered comparison: `policy` against `rival`, both trained on `train_scene` demos and
    rolled out in `scene`, on the share of episodes that reach `phase` (the task's last phase by default).
    A preset's comparisons are declared before its campaign and Holm-adjusted together; every other
    comparison in a report is exploratory."""

    row: str  # the paper's row it settles, e.g. "Table 2, cube"
    policy: str
    rival: str
    train_scene: str = "normal"
    scene: str = "normal"
    phase: str | None = None
    # The paper's success % of the policy and of the rival in that row and phase.
    paper: tuple[float, float] | None = None


@dataclass(frozen=True)
class BenchPreset:
    name: str
    description: str
    tasks: tuple[str, ...]
    contenders: tuple[str, ...]
    eval_scenes: tuple[str, ...]
    # Extra runs trained on demos of another scene (paper Table 3): contender -> training scenes.
    extra_train_scenes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    num_demos: int = 50
    height: int = 120
    width: int = 160
    steps: int = 5000
    batch_size: int = 8
    eval_episodes: int = 20
    eval_batch_size: int = 1
    # The between-seed SD of a run's success rate, in points, that `--plan` assumes to say which difference
    # the seeds resolve (`report.analyse.protocol.detectable_difference`): campaign 1's, measured over its
    # six primary cells (docs/benchmarks/README.md, "Protocol").
    seed_sd_points: float = 12.3
    # Whether `eval_batch_size` envs run in worker processes (--eval.use_async_envs); LeRobot's default,
    # and LeRobot falls back to one in-process env at batch 1.
    eval_async_envs: bool = True
    # Steps per evaluation episode (gym-aloha's 400 unless a preset shortens it).
    episode_length: int = 400
    num_workers: int = 1
    device: str = "cpu"
    # Mixed precision in training, for every contender alike (`lerobot-train --policy.use_amp`: bf16
    # autocast on the CPU, Accelerate's default half type on CUDA). Evaluation always runs in fp32.
    use_amp: bool = False
    # The model every contender is sized by: a policy preset of configs/policy/ (`focal_cvae_cpu` for
    # configs/policy/focal_cvae_cpu.yaml), None for FocalCVAEConfig's defaults. focal_cvae trains it as it
    # is; ACT gets its transformer widths, chunk and learning rates (`Contender.policy_fields`).
    policy_preset: str | None = None
    # Pilot contenders this preset trains beside the library's (a file as studies/pilot_contenders.yaml;
    # `bench.contenders.pilot_contenders`), None for the library's alone or `$LEROBOT_FOCAL_PILOTS`.
    contenders_file: str | None = None
    # Scenes of the Fig. 5 modality-attention episode (focal_cvae trained on normal demos).
    attention_scenes: tuple[str, ...] = ("normal", "background_color")
    # Processes that record demonstrations in parallel (lerobot-focal-record-sim --num-workers).
    record_workers: int = 1
    # Held-out demonstrations per task and training scene for the offline action error
    # (bench/run/offline.py); their seeds start at `heldout_seed`, disjoint from the training demos' (from
    # 0) and the evaluation episodes' (from 100000).
    heldout_demos: int = 10
    heldout_seed: int = 10_000
    # Which training attempt of a run the pre-registered analysis uses when a run was trained more than
    # once (a lost work dir): "first complete", the first attempt whose every declared evaluation ran.
    # The report shows every attempt (`attempts.json` beside results.json) whatever the rule.
    attempt_rule: str = "first complete"
    # Two claims, two budgets. `steps` is the declared budget of the tables: success there measures
    # learning speed. `convergence_steps`, declared beside it, is the budget of final success: a run
    # trained to it (`lerobot-train --resume` from `steps`) measures what the policy reaches, not how fast.
    # None: the preset makes the learning-speed claim only.
    convergence_steps: int | None = None
    # Checkpoints saved per training run (--save_freq = steps // curve_points): the points of the curve.
    curve_points: int = 8
    # Held-out frames scored per checkpoint (spread evenly over every 5th frame; None = all of those).
    # 200 frames x 50 actions x 14 joints = 140k action entries per checkpoint (normal and depth-blanked).
    offline_frames: int | None = 200
    # Held-out action error under perception deficiency: every run is also scored on held-out demos
    # recorded in each of its other evaluation scenes (same seeds, so the same trajectories under other
    # light; depth is the same), at its checkpoints every `shifted_heldout_every` steps (`offline-shift/*`
    # stages). Seconds per checkpoint where a rollout cell costs many minutes. None: not scored.
    shifted_heldout_every: int | None = None
    # The rollout curve, a diagnostic of learning speed: `rollout_curve_contender`'s normal-trained
    # checkpoints at these steps, each rolled out in `rollout_curve_episodes` normal-scene episodes
    # (`curve/*` stages; the steps must be checkpoint steps, multiples of steps // curve_points). That
    # run trains to the last curve step if it lies beyond `steps`; it is evaluated at `steps`.
    rollout_curve_steps: tuple[int, ...] = ()
    rollout_curve_contender: str = "act"
    rollout_curve_episodes: int = 20
    # Contenders whose normal-trained run is also rolled out at the curve steps up to `steps` (they do
    # not train beyond the budget): a curve each beside the curve contender's, so that policies are
    # compared over several checkpoints and not only at one, whose success can swing by tens of points
    # between neighbouring checkpoints (docs/benchmarks/log.md has a measured case).
    rollout_curve_compared: tuple[str, ...] = ()
    # The share of normal-scene episodes the curve's contender must transfer (the last phase) at the
    # budget: the report names the smallest curve step that reaches it, or the best one.
    rollout_curve_target: float = 0.5
    # Training seeds: every run is trained once per seed, and the seeds are a policy's replicates.
    seeds: tuple[int, ...] = (DEFAULT_SEED,)
    # Checkpoints evaluated per run (K) in its training scene (the primary cell): the one at `steps` and
    # the K - 1 saved before it, each in `eval_episodes` episodes on the same environment seeds. In its
    # other evaluation scenes (secondary cells) a run is rolled out at `steps` only.
    eval_checkpoints: int = 1
    # Reference contenders, trained with the first seed only: rows that show what a user gets from a
    # configuration (e.g. stock LeRobot ACT), not rivals in a pre-registered comparison.
    reference_contenders: tuple[str, ...] = ()
    comparisons: tuple[Comparison, ...] = ()
    # Robustness curve: severities below 1 (`--env.severity`) at which every normal-trained run is also
    # rolled out in each of its other evaluation scenes, at the budget's checkpoint, `eval_episodes` each;
    # severity 0 is its normal cell and 1 its secondary cell (`eval-severity/*` stages).
    robustness_severities: tuple[float, ...] = ()
    # Whether the default `--output` is the committed docs/benchmarks/<name> (results worth publishing)
    # or <work dir>/report (the smoke preset: its numbers mean nothing and must not dirty the tree).
    publish: bool = True

    def __post_init__(self):
        save_freq = max(1, self.steps // self.curve_points)
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(
                f"Preset {self.name!r}: `seeds` must be distinct and not empty. Got {self.seeds}."
            )
        if not 1 <= self.eval_checkpoints <= self.steps // save_freq:
            raise ValueError(
                f"Preset {self.name!r}: `eval_checkpoints` must be between 1 and the {self.steps // save_freq} "
                f"checkpoints saved up to `steps`. Got {self.eval_checkpoints}."
            )
        if self.convergence_steps is not None and self.convergence_steps <= self.steps:
            raise ValueError(
                f"Preset {self.name!r}: `convergence_steps` must exceed the learning-speed budget `steps` "
                f"({self.steps}). Got {self.convergence_steps}."
            )
        if any(not 0 < severity < 1 for severity in self.robustness_severities):
            raise ValueError(
                f"Preset {self.name!r}: `robustness_severities` lie strictly between 0 (the normal cell) and "
                f"1 (the secondary cell). Got {self.robustness_severities}."
            )
        unknown = {name for c in self.comparisons for name in (c.policy, c.rival)} - set(self.contenders)
        if unknown:
            raise ValueError(
                f"Preset {self.name!r}: `comparisons` name contenders {sorted(unknown)} that are not among "
                f"its contenders {list(self.contenders)}."
            )
        off_grid = [s for s in self.rollout_curve_steps if s % save_freq or s <= 0]
        if off_grid:
            raise ValueError(
                f"Preset {self.name!r}: `rollout_curve_steps` must be checkpoint steps (positive multiples "
                f"of steps // curve_points = {save_freq}). Got {off_grid}."
            )

    def is_curve_run(self, run: Run) -> bool:
        """Whether `run` is the one the rollout curve is drawn from (its contender on normal demos, the
        first seed)."""
        return (
            run.contender == self.rollout_curve_contender
            and run.train_scene == "normal"
            and run.seed == self.seeds[0]
        )

    def curve_steps(self, run: Run) -> tuple[int, ...]:
        """The rollout-curve steps at which `run`'s checkpoints are rolled out (none for most runs): every
        curve step for the curve's run, those up to `steps` for a compared contender's run on normal demos
        with the first seed."""
        if self.is_curve_run(run):
            return self.rollout_curve_steps
        if (
            run.contender in self.rollout_curve_compared
            and run.train_scene == "normal"
            and run.seed == self.seeds[0]
        ):
            return tuple(step for step in self.rollout_curve_steps if step <= self.steps)
        return ()

    def eval_steps(self) -> tuple[int, ...]:
        """The checkpoint steps every run is evaluated at: the last `eval_checkpoints` up to `steps`."""
        save_freq = max(1, self.steps // self.curve_points)
        return tuple(self.steps - k * save_freq for k in reversed(range(self.eval_checkpoints)))

    def train_steps(self, run: Run) -> int:
        """Steps `run` trains for: `steps`, or the last rollout-curve step for the curve's run."""
        if self.is_curve_run(run):
            return max((self.steps, *self.rollout_curve_steps))
        return self.steps

    def runs(
        self,
        tasks: tuple[str, ...] | None = None,
        contenders: tuple[str, ...] | None = None,
        scenes: tuple[str, ...] | None = None,
        seeds: tuple[int, ...] | None = None,
    ) -> list[Run]:
        """The preset's runs, optionally restricted to some tasks, contenders, evaluation scenes or
        training seeds.

        Seed-major: every contender's first seed comes before any second seed, so a campaign cut short
        holds whole replicates; the reference contenders (one seed) come last."""
        tasks = tasks or self.tasks
        contenders = contenders or self.contenders
        eval_scenes = tuple(s for s in self.eval_scenes if scenes is None or s in scenes)
        runs = []
        for task in tasks:
            for index, seed in enumerate(self.seeds):
                if seeds is not None and seed not in seeds:
                    continue
                for contender in contenders:
                    if contender in self.reference_contenders and index > 0:
                        continue
                    runs.append(Run(task, "normal", contender, eval_scenes, seed))
                    for train_scene in self.extra_train_scenes.get(contender, ()):
                        extra = tuple(s for s in (train_scene,) if scenes is None or s in scenes)
                        runs.append(Run(task, train_scene, contender, extra, seed))
        runs.sort(key=lambda run: run.contender in self.reference_contenders)
        return [run for run in runs if run.eval_scenes]

    def eval_steps_in(self, run: Run, scene: str) -> tuple[int, ...]:
        """The checkpoint steps `run` is rolled out at in `scene`: the last `eval_checkpoints` in its
        training scene (the primary cell), the budget's alone elsewhere."""
        return self.eval_steps() if scene == run.train_scene else (self.steps,)


SMOKE = BenchPreset(
    name="smoke",
    description="proves the pipeline end to end in a few minutes on CPU; its numbers mean nothing",
    publish=False,
    tasks=("transfer_cube",),
    # Protocol v2 in miniature: the equal-trunk rivals with two seeds, two checkpoints per primary cell,
    # a pre-registered comparison, and ACT + depth as a one-seed reference trained in normal and in
    # background_color (every stage kind of a campaign, with as few runs as that takes).
    contenders=("focal_cvae", "act_trainable_norm", "act_depth_trainable_norm"),
    reference_contenders=("act_depth_trainable_norm",),
    seeds=(1000, 2000),
    eval_checkpoints=2,
    extra_train_scenes={"act_depth_trainable_norm": ("background_color",)},
    comparisons=(Comparison("Table 2, cube", "focal_cvae", "act_trainable_norm", paper=(94, 86)),),
    eval_scenes=("normal", "background_color"),
    num_demos=2,
    height=48,
    width=64,
    steps=4,
    batch_size=2,
    eval_episodes=1,
    episode_length=40,
    num_workers=0,
    policy_preset="focal_cvae_smoke",
    attention_scenes=("normal", "background_color"),
    robustness_severities=(0.5,),
    heldout_demos=1,
    shifted_heldout_every=4,
    curve_points=2,
    rollout_curve_contender="act_trainable_norm",
    rollout_curve_steps=(2, 4),
    rollout_curve_compared=("focal_cvae",),
    rollout_curve_episodes=1,
)

CPU = BenchPreset(
    name="cpu",
    description="campaign 1: transfer cube at 120x160, 3 training seeds per policy (resumable; --plan gives its cost)",
    tasks=("transfer_cube",),
    # The paper's "ACT" and "baseline + depth" with a trunk normalised as focal_cvae's (every trunk from
    # random weights, trainable batch norm), focal_cvae first: a campaign cut short still holds the
    # policy under test and its rivals; stock LeRobot ACT (frozen norm, random weights) is a reference.
    contenders=("focal_cvae", "act_trainable_norm", "act_depth_trainable_norm", "act"),
    reference_contenders=("act",),
    seeds=(1000, 2000, 3000),
    # Primary cells: normal-trained runs in normal, background_color-trained runs in background_color;
    # secondary cells: normal-trained runs under the other perception deficiencies.
    eval_scenes=("normal", "dim", "shadow", "overexposed", "background_color"),
    extra_train_scenes=dict.fromkeys(
        ("focal_cvae", "act_trainable_norm", "act_depth_trainable_norm", "act"), ("background_color",)
    ),
    # The paper's rows, each settled on the final phase: Tables 2-3 against ACT, Tables 5-6 against
    # "baseline + depth", in the normal cell and in the background_color cell.
    comparisons=tuple(
        Comparison(f"Table {table}, cube{row}", "focal_cvae", rival, scene, scene, paper=paper)
        for rival, row, tables, papers in (
            ("act_trainable_norm", "", (2, 3), ((94, 86), (90, 82))),
            ("act_depth_trainable_norm", ", + depth", (5, 6), ((94, 92), (90, 72))),
        )
        for table, scene, paper in zip(tables, ("normal", "background_color"), papers, strict=True)
    ),
    num_demos=50,
    height=120,
    width=160,
    # The budget, declared by the rule of docs/benchmarks/budget_pilot (studies/budget_pilot.py) before
    # the campaign, and trained by every contender: the learning-speed claim. Final success: 3 x that.
    steps=4000,
    convergence_steps=12_000,
    # bf16 autocast in training for every contender (docs/benchmarks/amp_parity/ for its parity with fp32).
    use_amp=True,
    # Checkpoints every 500 steps; the primary cells pool the last three (3000, 3500, 4000).
    curve_points=8,
    eval_checkpoints=3,
    eval_episodes=10,
    robustness_severities=(0.5,),
    shifted_heldout_every=2000,
    # Both curves with equal trunks: learning speed per step, a diagnostic beside the budget.
    rollout_curve_contender="act_trainable_norm",
    rollout_curve_steps=(2000, 3000, 4000),
    rollout_curve_compared=("focal_cvae",),
    rollout_curve_episodes=20,
    batch_size=8,
    policy_preset="focal_cvae_cpu",
    record_workers=2,
)

GPU = BenchPreset(
    name="gpu",
    description="the paper's grid: both tasks, all contenders and ablations, 480x640, 50 demos, ACT's steps",
    tasks=("transfer_cube", "insertion"),
    contenders=(
        "act",
        "act_depth",
        "baseline",
        "baseline_mfa",
        "baseline_sat",
        "baseline_depth",
        "focal_cvae",
    ),
    eval_scenes=SCENES,
    extra_train_scenes=dict.fromkeys(("act", *ABLATIONS), ("background_color",)),
    num_demos=50,
    height=480,
    width=640,
    steps=100_000,
    batch_size=8,
    eval_episodes=50,
    eval_batch_size=10,
    num_workers=4,
    device="cuda",
    record_workers=8,
)

# The library's presets; studies (pilots, screens, campaigns) are files a user passes by path
# (`load_preset_file`, studies/presets/).
PRESETS = {p.name: p for p in (SMOKE, CPU, GPU)}
PRESET_FILE_SUFFIXES = (".yaml", ".yml")


def get_preset(name: str) -> BenchPreset:
    """A library preset by name, or a preset file by path (`load_preset_file`)."""
    if name.endswith(PRESET_FILE_SUFFIXES):
        return load_preset_file(Path(name))
    if name not in PRESETS:
        raise ValueError(
            f"`--preset` must be one of {list(PRESETS)}, or a preset file (.yaml), e.g. "
            f"studies/presets/cpu_screen.yaml. Got {name!r}."
        )
    return PRESETS[name]


def find_preset(name: str, folder: Path) -> BenchPreset:
    """The preset a report names (its results.json's "preset"): a library preset, else
    `<folder>/<name>.yaml`."""
    return PRESETS[name] if name in PRESETS else load_preset_file(folder / f"{name}.yaml")


def load_preset_file(path: Path) -> BenchPreset:
    """A preset file: `base` (a library preset's name, or another preset file's path relative to this
    one), optionally `contenders_file` (a pilot-contender file, relative to this one), and the
    `BenchPreset` fields that differ from the base. Lists become tuples, `comparisons` Comparisons.

    Raises:
        ValueError: no such file, no `base`, or a key that is no BenchPreset field.
    """
    if not path.is_file():
        raise ValueError(f"Preset file {path} does not exist; expected a .yaml file such as {_EXAMPLE}.")
    entries = yaml.safe_load(path.read_text()) or {}
    if not isinstance(entries, dict) or "base" not in entries:
        raise ValueError(f"{path} must map `base` and BenchPreset fields to values. Got {entries!r}.")
    base_name = str(entries.pop("base"))
    base = get_preset(str(path.parent / base_name) if base_name.endswith(PRESET_FILE_SUFFIXES) else base_name)
    valid = [f.name for f in fields(BenchPreset)]
    unknown = sorted(set(entries) - set(valid))
    if unknown:
        raise ValueError(f"{path}: {unknown} are not BenchPreset fields; valid: ['base', *{valid}].")
    if entries.get("contenders_file") is not None:
        entries["contenders_file"] = str((path.parent / entries["contenders_file"]).resolve())
    if "comparisons" in entries:
        entries["comparisons"] = tuple(Comparison(**_tuples(c)) for c in entries["comparisons"])
    return replace(base, **{k: v if k == "comparisons" else _tuples(v) for k, v in entries.items()})


_EXAMPLE = "studies/presets/cpu_screen.yaml"


def _tuples(value: object) -> object:
    """YAML's lists as the tuples BenchPreset's fields hold, at every depth."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value
