"""The CPU's bf16 features: what a run records as its machine, and the warning and refusal for bf16
autocast on a CPU that only emulates bf16."""

import logging

import pytest

from lerobot_focal import cpu_features
from lerobot_focal.cpu_features import cpu_description, native_bf16

AMD = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC
flags\t\t: fpu sse avx2 avx512f avx512_bf16 avx512_vnni
"""
INTEL = """processor\t: 0
model name\t: Intel(R) Xeon(R) Platinum 8488C
flags\t\t: fpu avx512f avx512_bf16 amx_bf16 amx_tile amx_int8
"""


def test_the_machine_names_the_cpu_and_its_bf16_features():
    assert cpu_description(AMD) == "AMD EPYC (avx512_bf16)"
    assert cpu_description(INTEL) == "Intel(R) Xeon(R) Platinum 8488C (amx_bf16, avx512_bf16)"
    assert cpu_description("model name\t: Old\nflags\t\t: fpu sse\n") == "Old (no bf16 matrix features)"
    assert cpu_description("") != ""  # no cpuinfo: the platform's name


def test_native_bf16_is_read_from_the_cpu_flags():
    assert native_bf16(AMD) is True and native_bf16(INTEL) is True
    assert native_bf16("model name\t: EPYC\nflags\t\t: fpu avx avx2 fma\n") is False
    assert native_bf16("") is None  # flags unknown: not refused


@pytest.mark.parametrize("config_class", ["focal_cvae", "act_trainable_norm"])
def test_a_policy_config_warns_of_bf16_autocast_on_a_cpu_that_emulates_it(config_class, monkeypatch, caplog):
    from lerobot_focal.policy import FocalCVAEConfig
    from lerobot_focal.policy.act_trainable_norm import ACTTrainableNormConfig

    make = {"focal_cvae": FocalCVAEConfig, "act_trainable_norm": ACTTrainableNormConfig}[config_class]
    monkeypatch.setattr(cpu_features, "native_bf16", lambda: False)
    with caplog.at_level(logging.WARNING):
        make(device="cpu", use_amp=False)
        assert not caplog.records
        make(device="cpu", use_amp=True)
    assert len(caplog.records) == 1 and "emulated bf16" in caplog.text and "use_amp off" in caplog.text
    caplog.clear()
    monkeypatch.setattr(cpu_features, "native_bf16", lambda: True)
    with caplog.at_level(logging.WARNING):
        make(device="cpu", use_amp=True)
    assert not caplog.records
