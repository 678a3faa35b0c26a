"""Which software and processor computed a trial, recorded beside its numbers.

Seeds fix what a trial does; they do not fix the floating-point arithmetic under it. Two
installs of the same geql can give trials that differ in the last bits, and boosted trees turn
a last-bit difference in a split's gain into another split and then another run: Visual Hill
Climbing's paper-preset tree rows moved between the 2026-12-16 and 2026-12-17 reports although
the code of the 16th reproduces the 17th's trials bit for bit on the 17th's machine. So every
trial file records the environment of the worker that computed it (on Ray, each machine its
own), and the report says under which environments its trials ran, so such a move can be told
apart from a change of the code.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
from collections.abc import Mapping
from importlib import metadata

# The packages whose arithmetic can reach a trial's numbers (for opencv, the first installed).
PACKAGES = ("numpy", "numba", "llvmlite", "scikit-learn", "scipy", "gymnasium")
OPENCV = (
    "opencv-python-headless",
    "opencv-python",
    "opencv-contrib-python-headless",
    "opencv-contrib-python",
)


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The processor's model name (Linux's ``/proc/cpuinfo``), else what ``platform`` says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as handle:
            for line in handle:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def cpu_features() -> str:
    """``"<n> CPUs, flags <digest>"``: what tells apart hosts of one model name.

    Virtual machines often report a bare model name ("AMD EPYC") for hosts whose arithmetic
    differs in the last bits (Visual Hill Climbing's reports of 2026-12-17 and 2026-12-21, same
    software and code, apparently came from two such hosts); the instruction-set flags (Linux's
    ``/proc/cpuinfo``, as a short SHA-256 of their sorted list) and the CPU count the process
    sees may tell them apart.
    """
    count = os.cpu_count() or 0
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as handle:
            for line in handle:
                key, _, value = line.partition(":")
                if key.strip() in ("flags", "Features") and value.strip():
                    flags = " ".join(sorted(value.split()))
                    digest = hashlib.sha256(flags.encode()).hexdigest()[:8]
                    return f"{count} CPUs, flags {digest}"
    except OSError:
        pass
    return f"{count} CPUs"


@functools.lru_cache(maxsize=1)
def software_environment() -> dict[str, str]:
    """The Python, platform, processor and :data:`PACKAGES` versions of the running process."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        found[name] = _version(name) or "not installed"
    found["opencv"] = next(
        (f"{version} ({name})" for name in OPENCV if (version := _version(name))),
        "not installed",
    )
    found["platform"] = f"{platform.system()}-{platform.machine()}"
    found["cpu"] = cpu_model()
    found["cpu_features"] = cpu_features()
    return dict(found)


def tally(counts: dict[str | None, int], environment: object) -> None:
    """Count one trial in ``counts`` under its recorded environment (None: not recorded)."""
    key = describe(environment) if isinstance(environment, Mapping) else None
    counts[key] = counts.get(key, 0) + 1


def describe(environment: Mapping[str, object]) -> str:
    """One line: ``numpy 2.4.6, ...; Python 3.11.9, Linux-x86_64, <cpu>, <cpu features>``."""
    where_keys = ("python", "platform", "cpu", "cpu_features")
    packages = ", ".join(f"{k} {v}" for k, v in environment.items() if k not in where_keys)
    where = ", ".join(str(environment[k]) for k in where_keys if k in environment)
    return f"{packages}; Python {where}" if "python" in environment else packages
