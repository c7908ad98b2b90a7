"""The CPU's model and bf16 features, from /proc/cpuinfo (Linux): the machine a benchmark run records, and
whether bf16 autocast (`use_amp`) pays on this CPU."""

import platform
from pathlib import Path

# Features with native bf16 arithmetic: AMX tiles, or AVX-512 bf16 dot products. Without one, torch's CPU
# autocast emulates bf16 and runs slower than fp32.
BF16_FEATURES = ("amx_bf16", "avx512_bf16")


def _cpu_fields(cpuinfo: str | None) -> dict[str, str]:
    """/proc/cpuinfo's "model name" and "flags" (of its first CPU), or those of `cpuinfo` given as text."""
    if cpuinfo is None:
        path = Path("/proc/cpuinfo")
        cpuinfo = path.read_text() if path.is_file() else ""
    fields: dict[str, str] = {}
    for key, _, value in (line.partition(":") for line in cpuinfo.splitlines()):
        if key.strip() in ("model name", "flags"):
            fields.setdefault(key.strip(), value.strip())
    return fields


def cpu_description(cpuinfo: str | None = None) -> str:
    """The CPU model and its bf16 features, e.g. "AMD EPYC (avx512_bf16)", from /proc/cpuinfo (Linux);
    elsewhere the platform's processor name."""
    fields = _cpu_fields(cpuinfo)
    model = fields.get("model name") or platform.processor() or platform.machine()
    flags = set(fields.get("flags", "").split())
    features = [f for f in BF16_FEATURES if f in flags]
    return f"{model} ({', '.join(features) or 'no bf16 matrix features'})" if "flags" in fields else model


def native_bf16(cpuinfo: str | None = None) -> bool | None:
    """Whether the CPU has one of `BF16_FEATURES`; None where its flags are unknown (no /proc/cpuinfo)."""
    fields = _cpu_fields(cpuinfo)
    if "flags" not in fields:
        return None
    return any(f in fields["flags"].split() for f in BF16_FEATURES)


def emulates_bf16(device: str | None, use_amp: bool) -> bool:
    """Whether bf16 autocast (`use_amp`) on `device` would run on a CPU known to lack native bf16."""
    return use_amp and device == "cpu" and native_bf16() is False


def emulated_bf16_warning(device: str | None, use_amp: bool) -> str | None:
    """The warning for a policy config that asks for bf16 autocast on a CPU without native bf16, else None."""
    if not emulates_bf16(device, use_amp):
        return None
    return (
        f"use_amp=true on this CPU, {cpu_description()}, trains in emulated bf16: it has neither "
        "avx512_bf16 nor amx_bf16, and a training step takes many times as long as in fp32 "
        "(docs/cost.md#training-in-bf16-with-fused-adamw). Leave --policy.use_amp off on this machine."
    )
