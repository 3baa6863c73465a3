"""Numeric precision chosen for the machine: ``auto`` -> Lightning's ``bf16-mixed`` or ``32-true``.

bfloat16 autocast pays off only where the hardware computes in bf16: a CPU with AVX-512 BF16 or AMX
(the ``avx512_bf16`` / ``amx_bf16`` flags), or a CUDA GPU that supports bf16. On any other CPU PyTorch
emulates bf16 and an iteration of the quick recipe is about 12x slower than float32, so ``auto``
resolves to float32 there. The choice reads the hardware, never a start-up timing: the same machine
gives the same precision, and so the same results.

One vocabulary serves training, test and navigation: ``auto`` plus Lightning's own values
(``32-true``, ``bf16-mixed``, ...). Lightning does not accept ``auto``; `resolve_precision` turns it
into a Lightning value before a ``Trainer`` is built. An explicit value always wins.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from semsight_bench.errors import UserError

AUTO = "auto"
FLOAT32 = "32-true"
BF16_MIXED = "bf16-mixed"
#: Precisions a config may name for navigation (the model's forward pass): auto, float32, bf16 autocast.
NAVIGATION_PRECISIONS = (AUTO, FLOAT32, BF16_MIXED)
#: CPU flags (``/proc/cpuinfo``) of instructions that compute in bfloat16 natively.
BF16_CPU_FLAGS = ("avx512_bf16", "amx_bf16")
#: oneDNN ISA caps (``ONEDNN_MAX_CPU_ISA``) under which its bf16 kernels are still native.
_ONEDNN_BF16_ISAS = ("AVX512_CORE_BF16", "AVX512_CORE_AMX", "AVX512_CORE_AMX_FP16", "AVX10_1_512_AMX",
                     "AVX10_1_512_AMX_FP16", "AVX10_2_512_AMX_2", "ALL", "DEFAULT")


@dataclass(frozen=True)
class MachineInfo:
    """What the precision choice reads: the CPU model, PyTorch's CPU kernel level, bf16 flags, the GPU."""

    cpu_model: str
    cpu_capability: str  # torch.backends.cpu.get_cpu_capability(): "AVX2", "AVX512", ...
    cpu_bf16_flags: tuple[str, ...]  # those of BF16_CPU_FLAGS the CPU reports
    onednn_max_isa: str | None  # ONEDNN_MAX_CPU_ISA, when set
    cuda_device: str | None  # the first CUDA device's name, or None
    cuda_bf16: bool

    @property
    def cpu_bf16_native(self) -> bool:
        """The CPU runs bf16 kernels natively (a flag, and oneDNN not capped below its bf16 ISA)."""
        capped = self.onednn_max_isa is not None and self.onednn_max_isa.upper() not in _ONEDNN_BF16_ISAS
        return bool(self.cpu_bf16_flags) and not capped

    def describe(self) -> str:
        """One line: CPU model, capability, bf16 flags (and the GPU)."""
        flags = ", ".join(self.cpu_bf16_flags) or "no avx512_bf16/amx_bf16"
        cap = f", ONEDNN_MAX_CPU_ISA={self.onednn_max_isa}" if self.onednn_max_isa else ""
        gpu = (f"; GPU {self.cuda_device} (bf16 {'yes' if self.cuda_bf16 else 'no'})"
               if self.cuda_device else "")
        return f"CPU {self.cpu_model}, torch capability {self.cpu_capability}, {flags}{cap}{gpu}"


@dataclass(frozen=True)
class PrecisionChoice:
    """A resolved precision (a Lightning value), what was asked, and why."""

    value: str
    requested: str
    reason: str

    @property
    def bf16(self) -> bool:
        return self.value.startswith("bf16")

    def to_dict(self) -> dict[str, str]:
        return {"precision": self.value, "precision_requested": self.requested,
                "precision_reason": self.reason}


def _cpuinfo() -> tuple[str, set[str]]:
    """(model name, flags) from ``/proc/cpuinfo``; the platform's processor string and no flags elsewhere."""
    path = Path("/proc/cpuinfo")
    model, flags = "", set()
    if path.is_file():
        for line in path.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key == "model name" and not model:
                model = value.strip()
            elif key in ("flags", "Features") and not flags:
                flags = set(value.split())
    return model or platform.processor() or platform.machine(), flags


@lru_cache(maxsize=1)
def detect_machine() -> MachineInfo:
    """Read the machine once per process (tests replace this function to fake another machine)."""
    import torch  # lazy: torch costs ~4 s; `semsight-bench --help` imports this module (navigate's flags)

    model, flags = _cpuinfo()
    cuda = torch.cuda.is_available()
    return MachineInfo(
        cpu_model=model,
        cpu_capability=str(torch.backends.cpu.get_cpu_capability()),
        cpu_bf16_flags=tuple(f for f in BF16_CPU_FLAGS if f in flags),
        onednn_max_isa=os.environ.get("ONEDNN_MAX_CPU_ISA") or None,
        cuda_device=torch.cuda.get_device_name(0) if cuda else None,
        cuda_bf16=bool(cuda and torch.cuda.is_bf16_supported()),
    )


def resolve_precision(requested: Any, accelerator: Any = AUTO, machine: MachineInfo | None = None,
                      where: str = "precision") -> PrecisionChoice:
    """``auto`` -> ``bf16-mixed`` where the device computes bf16 natively, else ``32-true``; any other
    value is returned as given (an explicit precision wins). ``where`` names the key in errors."""
    text = AUTO if requested is None else str(requested)
    if text != AUTO:
        if text in ("32", "bf16"):
            raise UserError(f"{where}: {text!r} is not a precision name any more; use 32-true, bf16-mixed or "
                            "auto")
        return PrecisionChoice(text, text, "set explicitly")
    machine = machine or detect_machine()
    accelerator = AUTO if accelerator is None else str(accelerator).lower()  # Lightning's default: auto
    if machine.cuda_device is not None and accelerator in (AUTO, "gpu", "cuda"):  # runs on the CUDA device
        if machine.cuda_bf16:
            return PrecisionChoice(BF16_MIXED, AUTO, f"GPU {machine.cuda_device} supports bf16")
        return PrecisionChoice(FLOAT32, AUTO, f"GPU {machine.cuda_device} has no bf16 support")
    if machine.cpu_bf16_native:
        return PrecisionChoice(BF16_MIXED, AUTO,
                               f"the CPU computes bf16 natively ({', '.join(machine.cpu_bf16_flags)})")
    if machine.cpu_bf16_flags:
        why = f"oneDNN is capped at {machine.onednn_max_isa}"
    else:
        why = "the CPU has no avx512_bf16/amx_bf16 (bf16 would be emulated, about 12x slower)"
    return PrecisionChoice(FLOAT32, AUTO, f"float32: {why}")


def check_navigation_precision(value: Any, where: str = "--precision") -> str:
    """Validate a navigation precision name (auto, 32-true, bf16-mixed); returns it."""
    if value not in NAVIGATION_PRECISIONS:
        raise UserError(f"{where}: expected one of {', '.join(NAVIGATION_PRECISIONS)}, got {value!r}")
    return str(value)


def resolve_for_device(requested: str, device_type: str,
                       machine: MachineInfo | None = None) -> PrecisionChoice:
    """A navigation precision resolved for the model's device (``cpu`` or ``cuda``)."""
    return resolve_precision(requested, "cuda" if device_type == "cuda" else "cpu", machine)
