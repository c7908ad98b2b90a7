"""Contender flags parse into the configs lerobot-train builds, with equal budgets for every contender; the
pilot contenders are read from studies/pilot_contenders.yaml."""

import re
from pathlib import Path

import draccus
import lerobot.policies  # noqa: F401  (registers LeRobot's policy configs, as lerobot-train does)
import pytest
import yaml
from lerobot.configs.train import TrainPipelineConfig

from lerobot_focal.bench.contenders import (
    CONTENDERS,
    DEFAULT_PILOTS,
    PHOTOMETRIC_TRANSFORMS,
    PILOTS_ENV,
    get_contender,
    known_contenders,
    pilot_contenders,
)
from lerobot_focal.bench.presets import CPU, GPU, PRESETS, SMOKE, get_preset
from lerobot_focal.bench.provenance import preset_hash
from tests.bench.curve_preset import STUDIES

REPO = Path(__file__).resolve().parents[2]


def _parse(flags: list[str]) -> TrainPipelineConfig:
    return draccus.parse(TrainPipelineConfig, args=["--dataset.repo_id=local/x", *flags])


@pytest.mark.parametrize("name", list(known_contenders()))
def test_flags_build_the_intended_policy(name):
    contender = get_contender(name)
    policy = _parse(contender.train_flags(CPU)).policy
    assert policy.type == contender.policy_type
    assert (policy.dim_model, policy.chunk_size, policy.optimizer_lr) == (
        256,
        50,
        1e-4,
    )  # focal_cvae_cpu.yaml
    assert policy.pretrained_backbone_weights is None
    if contender.policy_type == "focal_cvae":
        assert (policy.use_depth, policy.use_mfa, policy.use_saliency) == (
            contender.use_depth,
            contender.use_mfa,
            contender.use_saliency,
        )
        # Without MFA the encoder is exactly as deep as ACT's.
        assert policy.n_encoder_layers_without_mfa == 2
        assert policy.rpe_table_size is None  # derived from the frames by validate_features()
    else:
        assert policy.n_encoder_layers == 2


def test_photometric_augmentation_is_lerobots_default_less_the_warp():
    from lerobot.transforms.transforms import ImageTransformsConfig

    jitter = _parse(get_contender("focal_cvae_color_jitter").train_flags(CPU)).dataset.image_transforms
    photometric = _parse(get_contender("act_photometric").train_flags(CPU)).dataset.image_transforms
    assert jitter.enable and photometric.enable
    assert jitter.tfs == ImageTransformsConfig().tfs and "affine" in jitter.tfs
    assert sorted(photometric.tfs) == ["brightness", "contrast", "hue", "saturation", "sharpness"]
    for name, tf in photometric.tfs.items():
        default = jitter.tfs[name]
        assert (tf.weight, tf.type) == (default.weight, default.type)
        assert {k: tuple(v) for k, v in tf.kwargs.items()} == {k: tuple(v) for k, v in default.kwargs.items()}


# The cpu preset's `lerobot-train` flags of three pilots, written out: the policy fields every contender
# shares, then ACT's or the rest of focal_cvae_cpu.yaml's with the ablation switches, then each pilot's own.
_SHARED_FLAGS = [
    "--policy.push_to_hub=false",
    "--policy.device=cpu",
    "--policy.use_amp=true",
    "--policy.pretrained_backbone_weights=null",
    "--policy.dim_model=256",
    "--policy.n_heads=8",
    "--policy.dim_feedforward=1024",
    "--policy.n_vae_encoder_layers=2",
    "--policy.latent_dim=32",
    "--policy.chunk_size=50",
    "--policy.optimizer_lr=0.0001",
    "--policy.optimizer_lr_backbone=0.0001",
    "--policy.vision_backbone=resnet18",
]
_FOCAL_FLAGS = [
    "--policy.depth_backbone_stages=3",
    "--policy.mfa_dim_feedforward=512",
    "--policy.encoder_dim_feedforward=512",
    "--policy.n_encoder_layers_without_mfa=2",
    "--policy.use_depth=true",
    "--policy.use_mfa=true",
    "--policy.use_saliency=true",
]
_PHOTOMETRIC_FLAG = (
    '--dataset.image_transforms.tfs={"brightness": {"weight": 1.0, "type": "ColorJitter", "kwargs": '
    '{"brightness": [0.8, 1.2]}}, "contrast": {"weight": 1.0, "type": "ColorJitter", "kwargs": {"contrast": '
    '[0.8, 1.2]}}, "saturation": {"weight": 1.0, "type": "ColorJitter", "kwargs": {"saturation": [0.5, 1.5]}}, '
    '"hue": {"weight": 1.0, "type": "ColorJitter", "kwargs": {"hue": [-0.05, 0.05]}}, "sharpness": {"weight": '
    '1.0, "type": "SharpnessJitter", "kwargs": {"sharpness": [0.5, 1.5]}}}'
)
EXPECTED_PILOT_FLAGS = {
    "focal_cvae_photometric": [
        "--policy.type=focal_cvae",
        *_SHARED_FLAGS,
        *_FOCAL_FLAGS,
        "--dataset.image_transforms.enable=true",
        _PHOTOMETRIC_FLAG,
    ],
    "act_photometric": [
        "--policy.type=act",
        *_SHARED_FLAGS,
        "--policy.n_action_steps=50",
        "--policy.n_encoder_layers=2",
        "--dataset.image_transforms.enable=true",
        _PHOTOMETRIC_FLAG,
    ],
    "focal_cvae_paper": [
        "--policy.type=focal_cvae",
        *_SHARED_FLAGS,
        *_FOCAL_FLAGS,
        "--policy.saliency_sites=[vae_encoder,encoder,decoder_self,decoder_cross]",
        "--policy.depth_gate=false",
        "--policy.modality_embedding=false",
        "--policy.reconstruction_loss=mse",
    ],
    "focal_cvae_gate_embed_valid_depth": [
        "--policy.type=focal_cvae",
        *_SHARED_FLAGS,
        *_FOCAL_FLAGS,
        "--policy.depth_gate=true",
        "--policy.modality_embedding=true",
        "--policy.depth_normalization=valid",
    ],
}


@pytest.mark.parametrize("name", list(EXPECTED_PILOT_FLAGS))
def test_pilot_flags_are_written_out(name):
    assert get_contender(name).train_flags(CPU) == EXPECTED_PILOT_FLAGS[name]


def test_the_valid_depth_pilot_reaches_the_policy_lerobot_train_builds():
    screen = get_preset(str(STUDIES / "cpu_screen.yaml"))
    assert "focal_cvae_gate_embed_valid_depth" in screen.contenders
    policy = _parse(get_contender("focal_cvae_gate_embed_valid_depth").train_flags(screen)).policy
    assert (policy.depth_normalization, policy.depth_gate, policy.modality_embedding) == ("valid", True, True)
    leading = _parse(get_contender("focal_cvae_gate_embed").train_flags(screen)).policy
    assert leading.depth_normalization == "dataset"
    # A new row leaves the screen's training settings, and so its runs' comparability, as they were.
    report = (REPO / "docs/benchmarks/cpu_screen/results.json").read_text()
    assert set(re.findall(r'"preset_hash": "([0-9a-f]+)"', report)) == {preset_hash(screen)}


def test_pilot_fields_read_from_the_file():
    pilots = pilot_contenders()
    assert pilots["focal_cvae_photometric"].rivals == ("act_photometric", "act")
    assert pilots["focal_cvae_photometric"].extra_flags[1] == PHOTOMETRIC_TRANSFORMS
    # Training seeds are the presets' `seeds`, never a pilot's flag.
    assert not [p.name for p in pilots.values() if any(f.startswith("--seed") for f in p.extra_flags)]
    assert pilots["focal_cvae_dense"].use_saliency is False
    assert pilots["focal_cvae_dense_vae"].overrides == {"saliency_sites": ("encoder", "decoder_self")}
    assert pilots["act_color_jitter"].view == "rgb" and pilots["act_color_jitter"].policy_type == "act"


def test_no_library_contender_is_a_pilot():
    names = yaml.safe_load(DEFAULT_PILOTS.read_text())
    assert DEFAULT_PILOTS == REPO / "studies/pilot_contenders.yaml"
    assert names and not set(names) & set(CONTENDERS)
    assert list(known_contenders()) == [*CONTENDERS, *names]


def test_presets_train_library_contenders_and_the_study_presets_resolve_their_pilots():
    assert list(PRESETS) == ["smoke", "cpu", "gpu"]  # the library's; the rest are files in studies/
    for preset in PRESETS.values():
        assert set(preset.contenders) <= set(CONTENDERS) and preset.contenders_file is None, preset.name
    studies = sorted(STUDIES.glob("*.yaml"))
    assert len(studies) >= 7
    for path in studies:
        study = get_preset(str(path))
        assert study.name == path.stem
        if set(study.contenders) - set(CONTENDERS):  # variants chosen from a pilot file it names
            assert Path(study.contenders_file) == DEFAULT_PILOTS, path.name
            pilots = pilot_contenders(Path(study.contenders_file))
            assert set(study.contenders) - set(CONTENDERS) <= set(pilots)


def test_a_preset_file_is_its_base_with_the_fields_it_sets(tmp_path):
    (tmp_path / "a.yaml").write_text("base: cpu\nname: a\nseeds: [1, 2]\nsteps: 2000\n")
    (tmp_path / "b.yaml").write_text(
        "base: a.yaml\nname: b\ncomparisons: [{row: r, policy: focal_cvae, rival: act, paper: [1, 2]}]\n"
    )
    b = get_preset(str(tmp_path / "b.yaml"))
    assert (b.name, b.seeds, b.steps, b.batch_size) == ("b", (1, 2), 2000, CPU.batch_size)
    assert b.comparisons[0].paper == (1, 2) and b.comparisons[0].scene == "normal"
    (tmp_path / "c.yaml").write_text("base: cpu\nstpes: 3\n")
    with pytest.raises(ValueError, match=r"\['stpes'\] are not BenchPreset fields"):
        get_preset(str(tmp_path / "c.yaml"))
    with pytest.raises(ValueError, match=r"Preset file .*absent.yaml does not exist"):
        get_preset(str(tmp_path / "absent.yaml"))
    with pytest.raises(ValueError, match=r"must be one of \['smoke', 'cpu', 'gpu'\], or a preset file"):
        get_preset("cpu_screen")


def test_an_unknown_contender_lists_the_library_and_the_pilots():
    with pytest.raises(
        ValueError, match=r"Unknown contender 'nope'\. Library contenders: \['act', .*'focal_cvae_paper'\]; "
    ) as error:
        get_contender("nope")
    assert f"the pilot contenders of {DEFAULT_PILOTS}: ['focal_cvae_all_sites'," in str(error.value)
    assert "'act_photometric'" in str(error.value)


def test_without_the_pilot_file_only_library_contenders_exist(tmp_path, monkeypatch):
    monkeypatch.setenv(PILOTS_ENV, str(tmp_path / "absent.yaml"))
    assert get_contender("act") is CONTENDERS["act"]
    assert known_contenders() == CONTENDERS
    with pytest.raises(
        ValueError, match=r"'act_photometric'\. Library contenders: .*no pilot file \(.*absent\.yaml does not"
    ):
        get_contender("act_photometric")


def test_the_environment_variable_names_another_pilot_file(tmp_path, monkeypatch):
    path = tmp_path / "pilots.yaml"
    path.write_text(
        "act_photometric_two:\n"
        "  paper_row: ACT, photometric, two transforms\n  policy_type: act\n  view: rgb\n"
        "  extra_flags: [augmentation, photometric, --dataset.image_transforms.max_num_transforms=2]\n"
    )
    monkeypatch.setenv(PILOTS_ENV, str(path))
    pilot = get_contender("act_photometric_two")
    assert pilot.extra_flags == (
        "--dataset.image_transforms.enable=true",
        PHOTOMETRIC_TRANSFORMS,
        "--dataset.image_transforms.max_num_transforms=2",
    )
    assert (pilot.use_depth, pilot.overrides, pilot.rivals) == (True, {}, ())
    assert list(known_contenders()) == [*CONTENDERS, "act_photometric_two"]
    with pytest.raises(
        ValueError, match="the pilot contenders of .*pilots.yaml: \\['act_photometric_two'\\]"
    ):
        get_contender("act_photometric")


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ("act: {paper_row: x, policy_type: act, view: rgb}", "'act' .*the name is a library contender's"),
        ("p: {paper_row: x, policy_type: act}", "its fields must be among .* and include .*'view'"),
        (
            "p: {paper_row: x, policy_type: act, view: rgb, seed: 2}",
            "its fields must be among .*Got .*'seed'",
        ),
        (
            "p: {paper_row: x, policy_type: diffusion, view: rgb}",
            "`policy_type` must be one of .*'diffusion'",
        ),
        ("p: {paper_row: x, policy_type: act, view: depth}", "`view` must be one of .*Got 'depth'"),
        ("p: {paper_row: x, policy_type: act, view: rgb, use_mfa: 1}", "`use_mfa` must be true or false"),
        (
            "p: {paper_row: x, policy_type: act, view: rgb, extra_flags: [jitter]}",
            "`--flag` or one of .*'jitter'",
        ),
        (
            "p: {paper_row: x, policy_type: act, view: rgb, extra_flags: [--seed=2000]}",
            "must not set `--seed`; a preset's `seeds` train every run once per seed. Got '--seed=2000'",
        ),
        (
            "p: {paper_row: x, policy_type: act, view: rgb, replicates: act}",
            "its fields must be among .*Got .*'replicates'",
        ),
        ("p: {paper_row: x, policy_type: act, view: rgb, rivals: [ghost]}", "must name contenders.*'ghost'"),
        ("p: {paper_row: x, policy_type: act, view: rgb, overrides: [a]}", "`overrides` must map"),
        ("- p", "must map contender names to their fields. Got list"),
    ],
)
def test_malformed_pilot_entries_are_refused(tmp_path, entry, match):
    path = tmp_path / "pilots.yaml"
    path.write_text(entry + "\n")
    with pytest.raises(ValueError, match=match):
        pilot_contenders(path)


def test_runs_of_the_cpu_preset_are_campaign_one():
    runs = CPU.runs()
    rivals = ("focal_cvae", "act_trainable_norm", "act_depth_trainable_norm")
    # 3 seeds x 2 training scenes for each rival with equal trunks, one seed x 2 for stock ACT: 20 runs.
    assert len(runs) == 20
    trained = {(r.contender, r.train_scene, r.seed) for r in runs}
    assert trained == {
        (c, scene, seed)
        for c in rivals
        for scene in ("normal", "background_color")
        for seed in (1000, 2000, 3000)
    } | {("act", "normal", 1000), ("act", "background_color", 1000)}
    deficient = {"normal", "dim", "shadow", "overexposed", "background_color"}
    assert all(set(r.eval_scenes) == deficient for r in runs if r.train_scene == "normal")
    assert all(r.eval_scenes == ("background_color",) for r in runs if r.train_scene != "normal")
    # Primary cells pool the last 3 checkpoints x 10 episodes; secondary cells the budget's alone.
    normal = next(r for r in runs if r.train_scene == "normal")
    assert CPU.eval_steps_in(normal, "normal") == (3000, 3500, 4000) and CPU.eval_episodes == 10
    assert CPU.eval_steps_in(normal, "dim") == (4000,)
    # The first seeds of the two equal-trunk curves; every run trains to the declared budget.
    assert CPU.curve_steps(normal) == (2000, 3000, 4000) and normal.contender == "focal_cvae"
    assert {CPU.train_steps(r) for r in runs} == {4000}


def test_gpu_preset_is_the_papers_grid():
    assert set(GPU.tasks) == {"transfer_cube", "insertion"}
    assert (GPU.height, GPU.width, GPU.num_demos, GPU.eval_episodes) == (480, 640, 50, 50)
    assert GPU.steps == 100_000  # LeRobot ACT's default step count
    assert {"baseline", "baseline_mfa", "baseline_sat", "baseline_depth", "focal_cvae"} <= set(GPU.contenders)


def test_selection_and_errors():
    runs = SMOKE.runs(contenders=("focal_cvae",), scenes=("normal",))
    assert [(r.label, r.eval_scenes) for r in runs] == [
        ("focal_cvae", ("normal",)),
        ("focal_cvae~seed2000", ("normal",)),
    ]
    with pytest.raises(ValueError, match="must be one of"):
        get_preset("huge")


def test_cpu_policy_yaml_equals_the_cpu_preset():
    """configs/policy/focal_cvae_cpu.yaml and the cpu preset's focal_cvae are one configuration."""
    train = draccus.parse(
        TrainPipelineConfig,
        args=["--dataset.repo_id=local/x", f"--config_path={REPO / 'configs/policy/focal_cvae_cpu.yaml'}"],
    )
    from_yaml = train.policy
    # The training run too: budget, batch and checkpoint spacing.
    assert (train.steps, train.batch_size) == (CPU.steps, CPU.batch_size)
    assert train.save_freq == CPU.steps // CPU.curve_points
    from_bench = _parse(get_contender("focal_cvae").train_flags(CPU)).policy
    # use_depth: the bench states it for its ablation rows; the YAML leaves it automatic (RGB-only works).
    ignored = {"pretrained_path", "repo_id", "tags", "license", "private", "use_depth"}
    differ = {
        name: (getattr(from_yaml, name), getattr(from_bench, name))
        for name in vars(from_bench)
        if name not in ignored and getattr(from_yaml, name) != getattr(from_bench, name)
    }
    assert not differ, f"focal_cvae_cpu.yaml vs the cpu preset (yaml, bench): {differ}"
    assert (from_bench.depth_downsample, from_bench.depth_backbone_stages) == (2, 3)
    assert from_bench.reconstruction_loss == "l1"
