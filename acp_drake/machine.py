"""Which machine computed a result: stored beside the code version in every evaluation's
results file, every checkpoint and every recorded episode.

A trial (or a demonstration, or a training run) is a function of its seed on one machine, but
contact, and a wedge at its tipping point, amplify differences in the last bits of
floating-point math, and torch, numpy and the C library pick their vector kernels by the CPU
they run on. The same trial on another CPU can end otherwise (README "Reproducible on one
machine"), so each result says where it was computed.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import platform
from pathlib import Path

LIBRARIES = ("drake", "torch", "numpy")  # whose builds compute the trial


def cpu_info(field: str) -> str | None:
    """A field of the first CPU in /proc/cpuinfo (Linux), or None."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.split(":", 1)[0].strip() == field:
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_flags_digest() -> str | None:
    """A short SHA-256 of the CPU's instruction-set flags: equal on CPUs that offer the same
    instructions, which one model name (e.g. "AMD EPYC" on a cloud VM) does not promise."""
    flags = cpu_info("flags")
    if flags is None:
        return None
    return hashlib.sha256(" ".join(sorted(flags.split())).encode()).hexdigest()[:12]


def library_version(name: str) -> str | None:
    """The installed distribution's version, or None where it is not installed."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.cache
def _machine_record() -> tuple:
    """machine_record's items, read once (torch imported only when first asked)."""
    import torch

    return (("cpu", cpu_info("model name") or platform.processor() or platform.machine()),
            ("cpu_flags", cpu_flags_digest()),
            ("cpu_capability", torch.backends.cpu.get_cpu_capability()),
            ("platform", platform.platform()),
            ("python", platform.python_version()),
            *((name, library_version(name)) for name in LIBRARIES))


def machine_record() -> dict:
    """{'cpu' (its model name), 'cpu_flags' (cpu_flags_digest), 'cpu_capability' (the
    vector instructions torch dispatches to, e.g. AVX512), 'platform', 'python', and each of
    LIBRARIES' versions}; read once per process."""
    return dict(_machine_record())


def same_numerics(a: dict | None, b: dict | None) -> bool:
    """Whether two machine records promise the same floating-point results: same CPU, vector
    instructions, Python and library versions (the platform string may differ by kernel
    release)."""
    if a is None or b is None:
        return False
    keys = ("cpu", "cpu_flags", "cpu_capability", "python", *LIBRARIES)
    return all(a.get(k) == b.get(k) for k in keys)
