"""focal_cvae under DistributedDataParallel: gradient layouts, and `lerobot-train` on 2 processes."""

import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.common.train_utils import load_training_batch_size, load_training_num_processes
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors

from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import TINY_POLICY_FLAGS, make_batch, make_config
from tests.policy.tiny_dataset import write_tiny_rgbd_dataset

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]
STRIDE_WARNING = "Grad strides do not match bucket view strides"


@pytest.mark.parametrize(
    "overrides",
    [{}, {"cameras": ("top", "angle")}, {"depth": False}, {"use_vae": False}],
    ids=["rgbd", "two_cameras", "rgb_only", "no_vae"],
)
def test_every_gradient_has_its_parameters_strides(overrides):
    # DDP's bucket views take each parameter's strides; a gradient laid out otherwise (also on a size-1
    # axis) is copied on every step and triggers STRIDE_WARNING.
    config = make_config(**overrides)
    policy = FocalCVAEPolicy(config).train()
    loss, _ = policy(make_batch(config))
    loss.backward()
    mismatched = {
        name: (p.stride(), p.grad.stride())
        for name, p in policy.named_parameters()
        if p.grad is not None and (p.grad.stride() != p.stride() or not p.is_contiguous())
    }
    assert not mismatched, mismatched


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_lerobot_train_on_two_processes_doubles_the_batch_and_saves_a_loadable_checkpoint(tmp_path):
    root = tmp_path / "tiny_rgbd"
    write_tiny_rgbd_dataset(root, episodes=2, frames=16)
    out_dir = tmp_path / "train"
    steps, batch_size, processes = 2, 2, 2
    cmd = [
        str(BIN / "accelerate"),
        "launch",
        "--multi_gpu",  # DDP; with ACCELERATE_USE_CPU=1 over gloo on CPU processes
        f"--num_processes={processes}",
        "--num_machines=1",
        f"--main_process_port={_free_port()}",
        "--mixed_precision=no",
        "--dynamo_backend=no",
        str(BIN / "lerobot-train"),
        f"--config_path={REPO / 'configs' / 'policy' / 'focal_cvae_cpu.yaml'}",  # the CPU preset, shrunk below
        "--dataset.repo_id=local/tiny_rgbd",
        f"--dataset.root={root}",
        f"--output_dir={out_dir}",
        f"--steps={steps}",
        f"--batch_size={batch_size}",
        "--num_workers=0",
        f"--save_freq={steps}",
        "--log_freq=1",
        "--wandb.enable=false",
        *TINY_POLICY_FLAGS,
    ]
    env = {**os.environ, "ACCELERATE_USE_CPU": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.run(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, timeout=600
    )
    output = proc.stdout
    assert proc.returncode == 0, output[-4000:]
    assert STRIDE_WARNING not in output, output[output.find(STRIDE_WARNING) - 200 :][:1500]

    # The effective batch is batch_size x processes: as LeRobot logs it, in the samples it counts per
    # step and in the world size it records in the checkpoint.
    effective = batch_size * processes
    assert f"Effective batch size: {batch_size} x {processes} = {effective}" in output, output[-4000:]
    logged = [(int(s), int(n)) for s, n in re.findall(r"step:(\d+) smpl:(\d+)", output)]
    assert logged == [(step, step * effective) for step in range(1, steps + 1)], logged
    last = out_dir / "checkpoints" / "last"
    assert load_training_num_processes(last) == processes
    assert load_training_batch_size(last) == batch_size

    # The checkpoint saved by rank 0 (unwrapped from DDP) loads and acts.
    ckpt = last / "pretrained_model"
    policy = FocalCVAEPolicy.from_pretrained(ckpt)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    sample = LeRobotDataset("local/tiny_rgbd", root=root)[3]
    obs = {k: v for k, v in sample.items() if k.startswith("observation.")}
    with torch.no_grad():
        action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, 14) and torch.isfinite(action).all()
