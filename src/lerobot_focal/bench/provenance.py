"""Where a trained run comes from: project commit, training demos, preset, library versions, machine.

Each training stage writes its record before `lerobot-train` starts, beside the run's folder
(`<task id>.training-provenance.json`: lerobot-train refuses an output folder that exists), and moves it
into the folder as `provenance.json` when training ends; a report written while a run trains reads the
record from beside the folder. A table compares runs only when they
trained on the same demonstrations (equal demo fingerprints) under the same preset (equal preset hashes);
`check_comparable` refuses anything else unless asked, and then names what differs.

The demo fingerprint hashes what a policy learns from: every frame's episode index, action and joint
state, in file order (the trajectory fingerprint), and the bytes of every video file of every camera
stream, colour and depth (the stream fingerprints). So the normal and background_color recordings of the
same seeds differ (same trajectories, other pixels), and so does a re-rendered or re-encoded recording.
A run's record holds the fingerprint of the recording it came from (the one its table compares) and of
the view it trained on (the recording itself, or its RGB or depth-as-RGB view).
"""

import hashlib
import json
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from lerobot_focal.bench.presets import BenchPreset, train_scene_of
from lerobot_focal.cpu_features import cpu_description
from lerobot_focal.errors import UserError
from lerobot_focal.policy.presets import preset_policy_fields, resolved_policy_fields

PROVENANCE_FILE = "provenance.json"
TRAINING_SUFFIX = ".training-provenance.json"
FINGERPRINT_COLUMNS = ("episode_index", "action", "observation.state")
VERSIONED = ("lerobot", "torch", "mujoco", "lerobot_policy_focal_cvae")


def trajectory_fingerprint(dataset_root: Path) -> str:
    """sha256 (first 16 hex digits) of the recording's episode indices, actions and states, in order."""
    import pyarrow.parquet as pq

    files = sorted((dataset_root / "data").glob("**/*.parquet"))
    if not files:
        raise UserError(f"No data/**/*.parquet under {dataset_root}: not a LeRobotDataset recording.")
    digest = hashlib.sha256()
    for file in files:
        table = pq.read_table(file, columns=list(FINGERPRINT_COLUMNS))
        for column in FINGERPRINT_COLUMNS:
            values = table.column(column).to_pylist()
            digest.update(np.asarray(values, dtype=np.float64).tobytes())
    return digest.hexdigest()[:16]


def stream_fingerprints(dataset_root: Path) -> dict[str, str]:
    """Per video stream (`videos/<key>/`), sha256 (16 hex digits) of its files' paths and bytes."""
    streams = {}
    for stream in sorted(p for p in (dataset_root / "videos").glob("*") if p.is_dir()):
        digest = hashlib.sha256()
        for file in sorted(f for f in stream.rglob("*") if f.is_file()):
            digest.update(file.relative_to(stream).as_posix().encode())
            with file.open("rb") as handle:
                for block in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(block)
        streams[stream.name] = digest.hexdigest()[:16]
    return streams


def demo_fingerprint(dataset_root: Path) -> str:
    """sha256 (16 hex digits) of the trajectory fingerprint and every stream fingerprint: what was
    trained on, pixels included."""
    digest = hashlib.sha256(trajectory_fingerprint(dataset_root).encode())
    for key, value in stream_fingerprints(dataset_root).items():
        digest.update(f"{key}={value}".encode())
    return digest.hexdigest()[:16]


# The preset fields a training depends on. The others say which runs exist and how they are evaluated
# (contenders, seeds, scenes, episodes, comparisons, checkpoint frequency), so a preset that adds an
# evaluation keeps its trained runs comparable, and so does a new evaluation field of BenchPreset.
TRAINING_FIELDS = ("num_demos", "height", "width", "steps", "batch_size", "device", "use_amp")
# The model's settings in the hash, by key: the field of the preset's model (`policy_preset`) it is read
# from. These keys are the ones the hash has always had, so runs trained before the model moved into
# policy presets keep their hash; any other field the policy preset sets joins them.
MODEL_KEYS = {
    "dim_model": "dim_model",
    "n_heads": "n_heads",
    "dim_feedforward": "dim_feedforward",
    "n_encoder_layers": "n_encoder_layers_without_mfa",
    "n_vae_encoder_layers": "n_vae_encoder_layers",
    "latent_dim": "latent_dim",
    "chunk_size": "chunk_size",
    "mfa_dim_feedforward": "mfa_dim_feedforward",
    "encoder_dim_feedforward": "encoder_dim_feedforward",
    "depth_downsample": "depth_downsample",
    "depth_backbone_stages": "depth_backbone_stages",
    "backbone": "vision_backbone",
    "reconstruction_loss": "reconstruction_loss",
    "saliency_sites": "saliency_sites",
}
# Policy-preset fields that are not training settings of the model: the machine, and the preset's own
# Hub switch (the bench's precision and device are TRAINING_FIELDS).
_NOT_MODEL = ("device", "push_to_hub", "use_amp")


def training_settings(preset: BenchPreset) -> dict:
    """What a training under `preset` depends on: `TRAINING_FIELDS`, the learning rate and the model."""
    model = resolved_policy_fields(preset.policy_preset)
    size = {key: model[name] for key, name in MODEL_KEYS.items()}
    lr = model["optimizer_lr"]
    read = {*MODEL_KEYS.values(), *_NOT_MODEL, "optimizer_lr"}
    for name, value in preset_policy_fields(preset.policy_preset).items():
        if name not in read and not (name == "optimizer_lr_backbone" and value == lr):
            size[name] = value
    return {**{name: getattr(preset, name) for name in TRAINING_FIELDS}, "lr": lr, "size": size}


def preset_hash(preset: BenchPreset) -> str:
    """sha256 (16 hex digits) of the preset's training settings (`training_settings`): equal hashes, equal
    training settings."""
    settings = training_settings(preset)
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:16]


def project_commit() -> str | None:
    """The git commit of this project's checkout (with "-dirty" for uncommitted changes), None outside git."""
    repo = Path(__file__).resolve().parents[3]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, check=True
        ).stdout

    try:
        commit = git("rev-parse", "--short=12", "HEAD").strip()
        dirty = git("status", "--porcelain", "--untracked-files=no").strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return f"{commit}-dirty" if dirty else commit


def _version(package: str) -> str | None:
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def machine_description() -> str:
    import torch

    return (
        f"{platform.machine()}, {cpu_description()}, {torch.get_num_threads()} torch CPU threads, "
        f"{platform.system()} {platform.release()}, Python {platform.python_version()}, torch {torch.__version__}"
    )


def run_provenance(preset: BenchPreset, dataset_root: Path, recording: Path | None = None) -> dict:
    """The provenance record of a run trained on `dataset_root` (a view of `recording`, or the recording
    itself when None) under `preset`."""
    recording = recording or dataset_root
    return {
        "commit": project_commit(),
        "demo_fingerprint": demo_fingerprint(recording),
        "trajectory_fingerprint": trajectory_fingerprint(recording),
        "view_fingerprint": demo_fingerprint(dataset_root),
        "stream_fingerprints": stream_fingerprints(dataset_root),
        "demos": str(dataset_root),
        "preset": preset.name,
        "preset_hash": preset_hash(preset),
        "precision": "bf16 autocast" if preset.use_amp else "fp32",
        "versions": {package: _version(package) for package in VERSIONED},
        "machine": machine_description(),
        "python": platform.python_version(),
    }


def _training_record(train_dir: Path) -> Path:
    return train_dir.with_name(train_dir.name + TRAINING_SUFFIX)


def _write(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2) + "\n")


def write_training_provenance(train_dir: Path, record: dict) -> None:
    """The record of a run about to train (or resume) into `train_dir`, kept beside that folder."""
    _write(_training_record(train_dir), record)


def write_provenance(train_dir: Path, record: dict) -> None:
    """The record of a finished run, in its folder; the record kept while it trained goes."""
    _write(train_dir / PROVENANCE_FILE, record)
    _training_record(train_dir).unlink(missing_ok=True)


def read_provenance(train_dir: Path) -> dict | None:
    """The run's record: its finished one, else the one written when its training started, else None."""
    for path in (train_dir / PROVENANCE_FILE, _training_record(train_dir)):
        if path.exists():
            return json.loads(path.read_text())
    return None


def check_comparable(records: dict[str, dict | None], *, allow_mixed: bool = False) -> list[str]:
    """Raise UserError unless the runs of a table share one preset hash and, per task and training scene,
    one demo fingerprint (runs trained in background_color learn from that scene's demos by design).

    Runs trained on different views of one recording (RGB, depth as RGB) are compared by the fingerprint
    of the recording itself (`demo_fingerprint` of their records), which the views share.

    Args:
        records: "<run label>/<task>" (or a bare run label) -> its provenance (None: a run without one,
            e.g. trained before it existed).
        allow_mixed: report the differences instead of refusing them.

    Returns:
        One line per difference (empty when the runs are comparable or have no provenance at all).
    """
    known = {label: r for label, r in records.items() if r is not None}
    notes = []

    def demos_of(name: str) -> str:
        label, _, task = name.partition("/")
        return f"{task} {train_scene_of(label)}".strip()

    for key, what, within in (
        ("demo_fingerprint", "demonstrations", demos_of),
        ("preset_hash", "preset settings", lambda name: ""),
    ):
        by_set: dict[str, dict[str, list[str]]] = {}
        for label, record in sorted(known.items()):
            by_set.setdefault(within(label), {}).setdefault(record[key], []).append(label)
        for where, groups in by_set.items():
            if len(groups) > 1:
                notes.append(
                    f"different {what} ({key}{f', {where}' if where else ''}): "
                    + "; ".join(f"{value}: {', '.join(labels)}" for value, labels in groups.items())
                )
    missing = sorted(label for label, r in records.items() if r is None)
    if known and missing:
        notes.append(f"no provenance recorded for {', '.join(missing)}")
    if notes and not allow_mixed:
        raise UserError(
            "These runs did not train on the same demonstrations under the same preset, so one table "
            "would compare more than the policies: " + " | ".join(notes) + ". Train them in one work dir, "
            "or pass --allow-mixed-provenance to write the table with these differences marked."
        )
    return notes
