"""Resource caps: make this process as small as a KoreBot II (128 MB of RAM).

The cap is the address-space limit (RLIMIT_AS), set at start-up before the
world and the planner are built, so an allocation beyond it fails inside the
robot instead of the machine swapping.  The peak resident set size is read
back at exit for the summary.
"""

from __future__ import annotations

import re
import resource
import sys
from dataclasses import dataclass

from .errors import ResourceCapError

__all__ = ["DEFAULT_MEM_LIMIT_BYTES", "parse_size", "apply_memory_cap", "peak_rss_bytes", "CapReport", "format_mib"]

#: KoreBot II: 128 MB of RAM (paper, Sec. 2).
DEFAULT_MEM_LIMIT_BYTES = 128 * 1024 * 1024

_UNITS = {"": 1, "B": 1, "K": 1024, "KB": 1024, "KIB": 1024, "M": 1024**2, "MB": 1024**2, "MIB": 1024**2,
          "G": 1024**3, "GB": 1024**3, "GIB": 1024**3}


def parse_size(text: str) -> int:
    """``"64M"`` -> 67108864; also ``"128MiB"``, ``"1G"``, ``"500000"`` (bytes)."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([A-Za-z]*)\s*", text)
    if not match or match.group(2).upper() not in _UNITS:
        raise ResourceCapError(f"expected a size such as 64M, 128MiB or 1G, found {text!r}")
    value = int(float(match.group(1)) * _UNITS[match.group(2).upper()])
    if value < 16 * 1024 * 1024:
        raise ResourceCapError(f"expected a memory limit of at least 16M (Python itself needs that), found {text!r}")
    return value


@dataclass(frozen=True)
class CapReport:
    """What was applied: the requested limit, and the limit now in force."""

    requested_bytes: int | None
    soft_bytes: int | None
    note: str = ""


def apply_memory_cap(limit_bytes: int | None) -> CapReport:
    """Set RLIMIT_AS to ``limit_bytes`` (None: leave it).  Never raises the hard limit."""
    if limit_bytes is None:
        return CapReport(None, _current_soft())
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    target = limit_bytes if hard == resource.RLIM_INFINITY else min(limit_bytes, hard)
    used = _current_vm_bytes()
    if used is not None and used >= target:
        raise ResourceCapError(
            f"expected a memory limit above what this process already maps ({format_mib(used)}), "
            f"found {format_mib(target)}"
        )
    try:
        resource.setrlimit(resource.RLIMIT_AS, (target, hard))
    except (ValueError, OSError) as exc:
        raise ResourceCapError(f"could not set the address-space limit to {format_mib(target)}: {exc}") from exc
    note = "" if target == limit_bytes else f"hard limit {format_mib(hard)} is lower than requested"
    return CapReport(limit_bytes, target, note)


def _current_soft() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


def _current_vm_bytes() -> int | None:
    try:
        with open("/proc/self/status", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def peak_rss_bytes() -> int:
    """The largest resident set this process has had (ru_maxrss)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak if sys.platform == "darwin" else peak * 1024


def format_mib(n: int | None) -> str:
    return "unlimited" if n is None else f"{n / (1024 * 1024):.1f} MiB"
