"""Fixtures of the policy tests."""

import pytest

from lerobot_focal.policy.configuration_focal_cvae import FocalCVAEConfig
from tests.policy.tiny import make_config


@pytest.fixture
def tiny_config() -> FocalCVAEConfig:
    return make_config()
