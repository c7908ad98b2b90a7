import urllib.request

import pytest
import torch
import torchvision

from lerobot_focal.policy.layers.backbones import ResNetTrunk

WEIGHTS = "ResNet18_Weights.IMAGENET1K_V1"


@pytest.mark.parametrize("in_channels", [3, 1])
def test_trunk_shapes_and_frozen_batch_norm(in_channels):
    trunk = ResNetTrunk(in_channels=in_channels)
    features = trunk(torch.randn(2, in_channels, 64, 96))
    assert trunk.out_channels == 512 and features.shape == (2, 512, 2, 3)
    assert trunk.body.conv1.in_channels == in_channels
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in trunk.modules())
    assert "avgpool" not in dict(trunk.body.named_children()) and "fc" not in dict(
        trunk.body.named_children()
    )


def test_dilation_halves_the_downsampling():
    trunk = ResNetTrunk(name="resnet50", replace_final_stride_with_dilation=True)
    assert trunk.out_channels == 2048
    assert trunk(torch.randn(1, 3, 64, 64)).shape == (1, 2048, 4, 4)
    with pytest.raises(ValueError, match="bottleneck"):
        ResNetTrunk(name="resnet18", replace_final_stride_with_dilation=True)


@pytest.mark.parametrize("name,channels,weight_share", [("resnet18", 256, 0.26), ("resnet50", 1024, 0.37)])
def test_three_stage_trunk_stops_after_layer3(name, channels, weight_share):
    torch.manual_seed(0)
    full = ResNetTrunk(name=name, in_channels=1)
    cut = ResNetTrunk(name=name, in_channels=1, stages=3)
    cut.body.load_state_dict({k: v for k, v in full.body.state_dict().items() if not k.startswith("layer4")})
    x = torch.randn(2, 1, 60, 80)
    features = cut(x)
    assert (cut.out_channels, cut.downsampling) == (channels, 16) and features.shape == (2, channels, 4, 5)
    assert "layer4" not in dict(cut.body.named_children())
    # The same network as the full trunk's first three stages: its layer4 input.
    body = full.body
    stem = body.maxpool(body.relu(body.bn1(body.conv1(x))))
    torch.testing.assert_close(features, body.layer3(body.layer2(body.layer1(stem))))
    assert sum(p.numel() for p in cut.parameters()) < weight_share * sum(p.numel() for p in full.parameters())


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="`stages` must be 3 or 4. Got 2"):
        ResNetTrunk(stages=2)
    with pytest.raises(ValueError, match="needs `stages=4`"):
        ResNetTrunk(name="resnet50", replace_final_stride_with_dilation=True, stages=3)
    with pytest.raises(ValueError, match=r"resnet18.*resnet34.*resnet50.*Got 'resnet19'"):
        ResNetTrunk(name="resnet19")
    with pytest.raises(ValueError, match="expects"):
        ResNetTrunk(in_channels=1)(torch.randn(1, 3, 32, 32))


def test_unreachable_weights_give_a_clear_error(tmp_path, monkeypatch):
    # A real download attempt through a proxy that refuses connections, with an empty hub cache.
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    for var in ("https_proxy", "HTTPS_PROXY", "http_proxy", "HTTP_PROXY"):
        monkeypatch.setenv(var, "http://127.0.0.1:9")
    monkeypatch.delenv("no_proxy", raising=False)
    monkeypatch.delenv("NO_PROXY", raising=False)
    urllib.request.install_opener(urllib.request.build_opener())  # pick up the proxy variables
    try:
        with pytest.raises(RuntimeError, match="could not be downloaded.*pretrained_backbone_weights=None"):
            ResNetTrunk(weights=WEIGHTS)
    finally:
        urllib.request.install_opener(None)  # the next urlopen rebuilds its opener from the environment


def test_depth_stem_starts_from_summed_rgb_filters(tmp_path, monkeypatch):
    # Put a known checkpoint where torch.hub looks first, so "pretrained" loading runs offline.
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    url = torchvision.models.get_weight(WEIGHTS).url
    checkpoints = tmp_path / "hub" / "checkpoints"
    checkpoints.mkdir(parents=True)
    torch.manual_seed(0)
    state = torchvision.models.resnet18().state_dict()
    torch.save(state, checkpoints / url.rsplit("/", 1)[-1])
    rgb, depth = ResNetTrunk(weights=WEIGHTS), ResNetTrunk(in_channels=1, weights=WEIGHTS)
    torch.testing.assert_close(rgb.body.conv1.weight, state["conv1.weight"])
    torch.testing.assert_close(depth.body.conv1.weight, state["conv1.weight"].sum(1, keepdim=True))
    torch.testing.assert_close(depth.body.layer1[0].conv1.weight, state["layer1.0.conv1.weight"])
    # A grey image through the depth stem equals its 3-channel copy through the RGB stem.
    grey = torch.rand(1, 1, 32, 32)
    torch.testing.assert_close(depth.body.conv1(grey), rgb.body.conv1(grey.expand(-1, 3, -1, -1)))


def test_group_norm_trunk_normalises_per_sample():
    trunk = ResNetTrunk(in_channels=1, norm="group_norm").train()
    norms = [m for m in trunk.modules() if isinstance(m, torch.nn.GroupNorm)]
    assert norms and all(m.num_groups == 32 and m.weight.requires_grad for m in norms)
    x = torch.randn(2, 1, 64, 96)
    # Per-sample normalisation: a sample's features do not depend on the rest of the batch.
    torch.testing.assert_close(trunk(x)[:1], trunk(x[:1]))
    bn = ResNetTrunk(norm="batch_norm")
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in bn.modules())
    with pytest.raises(ValueError, match=r"`norm` must be one of .*group_norm.*Got 'layer_norm'"):
        ResNetTrunk(norm="layer_norm")


def test_batch_norm_trunk_on_one_value_per_channel_says_what_to_change():
    trunk = ResNetTrunk(in_channels=1, norm="batch_norm", stages=3).train()
    # 16 x 24 at stride 16: a 1 x 2 map, two values per channel, so batch 1 trains.
    assert trunk(torch.randn(1, 1, 16, 24)).shape == (1, 256, 1, 2)
    with pytest.raises(ValueError, match=r"1 image of 16 x 16 gives a 1 x 1 map at stride 16.*group_norm"):
        trunk(torch.randn(1, 1, 16, 16))
    assert trunk(torch.randn(2, 1, 16, 16)).shape == (2, 256, 1, 1)
    assert trunk.eval()(torch.randn(1, 1, 16, 16)).shape == (1, 256, 1, 1)  # running statistics
    group = ResNetTrunk(in_channels=1, norm="group_norm", stages=3).train()
    assert group(torch.randn(1, 1, 16, 16)).shape == (1, 256, 1, 1)


def test_depth_stem_without_weights_is_initialised_like_torchvision():
    torch.manual_seed(0)
    stem = ResNetTrunk(in_channels=1).body.conv1.weight.detach()
    # Kaiming normal, fan-out mode: std = sqrt(2 / (64 * 7 * 7)) = 0.0253; PyTorch's default would be 0.083.
    assert stem.shape == (64, 1, 7, 7)
    assert abs(float(stem.std()) - (2 / (64 * 49)) ** 0.5) < 0.002


@pytest.mark.parametrize("pretrained", [False, True])
def test_mask_channels_start_at_zero_and_the_image_channel_keeps_its_init(tmp_path, pretrained):
    weights = None
    if pretrained:
        torch.manual_seed(3)
        weights = str(tmp_path / "resnet18.pth")
        torch.save(torchvision.models.resnet18().state_dict(), weights)
    torch.manual_seed(0)
    plain = ResNetTrunk(in_channels=1, weights=weights, norm="batch_norm", stages=3)
    torch.manual_seed(0)
    masked = ResNetTrunk(in_channels=1, weights=weights, norm="batch_norm", stages=3, mask_channels=1)
    stem = masked.body.conv1.weight.detach()
    assert stem.shape == (64, 2, 7, 7) and masked.in_channels == 2
    assert torch.equal(stem[:, 1:], torch.zeros_like(stem[:, 1:]))
    assert torch.equal(stem[:, :1], plain.body.conv1.weight.detach())
    # Everything after the stem starts the same too, so at init the mask changes nothing.
    for (name, a), b in zip(plain.state_dict().items(), masked.state_dict().values(), strict=True):
        if name != "body.conv1.weight":
            assert torch.equal(a, b), name
    x = torch.rand(2, 1, 32, 48)
    mask = (torch.rand_like(x) > 0.5).float()
    torch.testing.assert_close(masked.eval()(torch.cat([x, mask], 1)), plain.eval()(x))
    with pytest.raises(ValueError, match=r"expects \(B, 2, H, W\)"):
        masked(x)
