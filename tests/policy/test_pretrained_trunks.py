"""Pretrained trunks as LeRobot users train them: a local weights file, the depth trunk's own norm, one
learning rate per parameter group, and checkpoints that load without the weights file."""

import pytest
import torch
import torchvision
from safetensors.torch import save_file
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_focal.policy.layers.backbones import ResNetTrunk
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import make_config


@pytest.fixture
def resnet18_file(tmp_path):
    """A resnet18 state dict with recognisable weights, saved as torch.save would (fc included)."""
    torch.manual_seed(7)
    state = torchvision.models.resnet18(weights=None).state_dict()
    path = tmp_path / "resnet18_weights.pth"
    torch.save(state, path)
    return path, state


def test_a_local_state_dict_initialises_both_trunks(resnet18_file):
    path, state = resnet18_file
    policy = FocalCVAEPolicy(make_config(pretrained_backbone_weights=str(path)))
    rgb, depth = policy.model.vision.rgb_backbone.body, policy.model.vision.depth_backbone.body
    torch.testing.assert_close(rgb.layer1[0].conv1.weight, state["layer1.0.conv1.weight"])
    torch.testing.assert_close(depth.layer2[0].conv1.weight, state["layer2.0.conv1.weight"])
    # The 1-channel depth stem: the RGB filters summed over colour.
    torch.testing.assert_close(depth.conv1.weight, state["conv1.weight"].sum(1, keepdim=True))
    # With pretrained weights "auto" keeps their statistics: frozen batch norm in both trunks.
    assert isinstance(rgb.bn1, FrozenBatchNorm2d) and isinstance(depth.bn1, FrozenBatchNorm2d)
    torch.testing.assert_close(rgb.bn1.running_mean, state["bn1.running_mean"])


def test_safetensors_and_a_state_dict_without_the_classifier(tmp_path, resnet18_file):
    _, state = resnet18_file
    path = tmp_path / "trunk.safetensors"
    save_file({k: v.contiguous() for k, v in state.items() if not k.startswith("fc.")}, str(path))
    trunk = ResNetTrunk(name="resnet18", weights=str(path), norm="frozen_batch_norm")
    torch.testing.assert_close(trunk.body.layer4[1].conv2.weight, state["layer4.1.conv2.weight"])


def test_bad_weights_files_say_what_is_wrong(tmp_path, resnet18_file):
    with pytest.raises(FileNotFoundError, match="does not exist.*ResNet18_Weights.IMAGENET1K_V1"):
        ResNetTrunk(name="resnet18", weights=str(tmp_path / "missing.pth"))
    path, state = resnet18_file
    with pytest.raises(ValueError, match="not a state dict of this ResNet: missing"):
        ResNetTrunk(name="resnet34", weights=str(path))  # resnet18's weights for a resnet34


def test_the_depth_trunk_has_its_own_norm(resnet18_file):
    path, _ = resnet18_file
    config = make_config(pretrained_backbone_weights=str(path), depth_backbone_norm="batch_norm")
    vision = FocalCVAEPolicy(config).model.vision
    assert isinstance(vision.rgb_backbone.body.bn1, FrozenBatchNorm2d)
    assert type(vision.depth_backbone.body.bn1) is torch.nn.BatchNorm2d
    assert config.depth_trunk_norm == "batch_norm" and config.trunk_norm == "frozen_batch_norm"
    with pytest.raises(ValueError, match="depth_backbone_norm"):
        make_config(depth_backbone_norm="layer_norm")


def test_one_learning_rate_per_group():
    config = make_config(optimizer_lr=1e-4, optimizer_lr_backbone=1e-5, optimizer_lr_depth_backbone=3e-5)
    policy = FocalCVAEPolicy(config)
    groups = policy.get_optim_params()
    assert [g.get("lr") for g in groups] == [None, 1e-5, 3e-5]  # None: the optimiser's lr (optimizer_lr)
    names = {id(p): n for n, p in policy.named_parameters()}
    rest, rgb, depth = ([names[id(p)] for p in g["params"]] for g in groups)
    assert rgb and all(n.startswith("model.vision.rgb_backbone.") for n in rgb)
    assert depth and all(n.startswith("model.vision.depth_backbone.") for n in depth)
    assert any(n.startswith("model.vision.mfa.") for n in rest)
    assert len(rest) + len(rgb) + len(depth) == sum(1 for p in policy.parameters() if p.requires_grad)
    # Without a depth learning rate the depth trunk follows the RGB trunk's.
    assert FocalCVAEPolicy(make_config(optimizer_lr_backbone=2e-5)).get_optim_params()[2]["lr"] == 2e-5


def test_a_checkpoint_loads_without_its_weights_file(tmp_path, resnet18_file):
    path, _ = resnet18_file
    policy = FocalCVAEPolicy(make_config(pretrained_backbone_weights=str(path)))
    with torch.no_grad():
        policy.model.vision.rgb_backbone.body.layer1[0].conv1.weight.add_(1.0)  # "trained"
    policy.save_pretrained(tmp_path / "ckpt")
    path.unlink()  # another machine: the file is gone
    loaded = FocalCVAEPolicy.from_pretrained(tmp_path / "ckpt")
    torch.testing.assert_close(
        loaded.model.vision.rgb_backbone.body.layer1[0].conv1.weight,
        policy.model.vision.rgb_backbone.body.layer1[0].conv1.weight,
    )
    assert isinstance(loaded.model.vision.rgb_backbone.body.bn1, FrozenBatchNorm2d)
