import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from lerobot_focal.policy.layers.partial_conv import PartialConv2d


def test_only_first_channels_are_convolved():
    torch.manual_seed(0)
    pconv = PartialConv2d(16, n_div=4)
    x = torch.randn(2, 16, 15, 20, requires_grad=True)
    y = pconv(x)
    assert y.shape == x.shape
    assert torch.equal(y[:, 4:], x[:, 4:])
    torch.testing.assert_close(y[:, :4], F.conv2d(x[:, :4], pconv.conv.weight, padding=1))
    y.square().sum().backward()
    assert pconv.conv.weight.grad is not None and x.grad.abs().sum() > 0


def test_partial_conv_has_a_quarter_of_the_conv_parameters():
    assert sum(p.numel() for p in PartialConv2d(32, n_div=4).parameters()) == 8 * 8 * 3 * 3


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="dim // n_div"):
        PartialConv2d(3, n_div=4)
    with pytest.raises(ValueError, match="kernel_size"):
        PartialConv2d(8, kernel_size=2)
    with pytest.raises(ValueError, match="expects"):
        PartialConv2d(8)(torch.randn(1, 4, 5, 5))
