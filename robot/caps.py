"""Resource caps: make this process as small as a KoreBot II (128 MB of RAM).

The cap is the address-space limit (RLIMIT_AS), set at start-up before the
world and the planner are built, so an allocation beyond it fails inside the
robot instead of the machine swapping.  The peak resident set size is read
back at exit for the summary.
"""

from __future__ import annotations

import math
import re
import resource
import sys
from dataclasses import dataclass

from .errors import ResourceCapError

__all__ = [
    "DEFAULT_MEM_LIMIT_BYTES", "EXIT_OUT_OF_MEMORY", "JOB_GROWTH_BYTES", "CapReport", "CapTooSmallError",
    "parse_size", "apply_memory_cap", "lift_memory_cap", "out_of_address_space", "cap_refused_message",
    "ran_out_message", "peak_rss_bytes", "peak_address_space_bytes", "format_mib",
]

#: KoreBot II: 128 MB of RAM (paper, Sec. 2).
DEFAULT_MEM_LIMIT_BYTES = 128 * 1024 * 1024
#: The robot's exit status when its memory cap is too small for the job.
EXIT_OUT_OF_MEMORY = 3
#: How much address space a job adds to what the robot's loaded code maps
#: (32.3 MiB with CPython 3.11 on Linux x86-64; 35.7 MiB when the plan
#: validator's planner is loaded too): 0.25 MiB for the paper's forklift job,
#: nothing measurable for four jobs on the larger warehouse
#: (``python benchmarks/robot_memory.py``); 2 MiB is the margin quoted when a
#: cap is too small, and the cap advised is that need in whole MiB (no
#: rounding to 4 MiB on top: for the paper's job the code maps 33.7 MiB, the
#: advice is 36M, and 34M already works).  A ``--render`` picture adds its
#: canvas on top.
JOB_GROWTH_BYTES = 2 << 20
_MIB = 1 << 20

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


class CapTooSmallError(ResourceCapError):
    """The process already maps more than the requested cap: nothing would run under it."""

    def __init__(self, cap_bytes: int, mapped_bytes: int) -> None:
        super().__init__(
            f"expected a memory limit above what this process already maps ({format_mib(mapped_bytes)}), "
            f"found {format_mib(cap_bytes)}"
        )
        self.cap_bytes = cap_bytes
        self.mapped_bytes = mapped_bytes


@dataclass(frozen=True)
class CapReport:
    """What was applied: the requested limit, the limit now in force, and what was mapped then."""

    requested_bytes: int | None
    soft_bytes: int | None
    note: str = ""
    mapped_bytes: int | None = None


def apply_memory_cap(limit_bytes: int | None, certain_bytes: int = 0) -> CapReport:
    """Set RLIMIT_AS to ``limit_bytes`` (None: leave it).  Never raises the hard limit.

    RLIMIT_AS bounds the whole address space, including what was mapped before
    it was set; a cap at or below that is refused (:class:`CapTooSmallError`).
    ``certain_bytes`` is what the job is sure to allocate on top (the
    ``--render`` canvas): a cap that cannot hold it is refused here too,
    rather than found out half-way through the job, where an allocation in
    the physics engine's C code may fail in a way no handler can word.
    """
    used = _current_vm_bytes()
    if limit_bytes is None:
        return CapReport(None, _current_soft(), mapped_bytes=used)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    target = limit_bytes if hard == resource.RLIM_INFINITY else min(limit_bytes, hard)
    if used is not None and used + certain_bytes >= target:
        raise CapTooSmallError(target, used)
    try:
        resource.setrlimit(resource.RLIMIT_AS, (target, hard))
    except (ValueError, OSError) as exc:
        raise ResourceCapError(f"could not set the address-space limit to {format_mib(target)}: {exc}") from exc
    note = "" if target == limit_bytes else f"hard limit {format_mib(hard)} is lower than requested"
    return CapReport(limit_bytes, target, note, used)


def lift_memory_cap() -> None:
    """Raise the soft limit back to the hard one, so that a process out of memory can still say so."""
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    try:
        resource.setrlimit(resource.RLIMIT_AS, (hard, hard))
    except (ValueError, OSError):
        pass  # the message is short; try to print it anyway


def out_of_address_space(exc: BaseException) -> bool:
    """Whether ``exc`` means the cap was hit: a MemoryError, or an extension module the loader could not map."""
    if isinstance(exc, MemoryError):
        return True
    text = str(exc).lower()
    return isinstance(exc, ImportError) and ("failed to map segment" in text or "cannot allocate memory" in text)


def cap_refused_message(exc: CapTooSmallError, picture_bytes: int = 0) -> str:
    """One line for a cap that the robot's loaded code (and its picture, if any) already fills, with the need.

    ``picture_bytes``: what drawing the ``--render`` picture adds (0: no picture).
    """
    need = exc.mapped_bytes + JOB_GROWTH_BYTES + picture_bytes
    return (
        f"the memory cap of {format_mib(exc.cap_bytes)} is too small for this job: the robot's code alone "
        f"maps {format_mib(exc.mapped_bytes)}, so the job needs about {format_mib(need)}{_picture(picture_bytes)} "
        f"(try --mem-limit {math.ceil(need / _MIB)}M or more)"
    )


def ran_out_message(cap: CapReport, when: str, picture_bytes: int = 0) -> str:
    """One line for running out of memory under the cap, with about what the job needs."""
    mapped = cap.mapped_bytes or 0
    limit = cap.soft_bytes or 0
    typical = mapped + JOB_GROWTH_BYTES + picture_bytes
    need = f"about {format_mib(typical)}" if typical > limit else f"more than {format_mib(limit)}"
    loaded = f" (its code maps {format_mib(mapped)})" if mapped else ""
    return (
        f"the memory cap of {format_mib(cap.soft_bytes)} is too small for this job: the robot ran out of "
        f"memory {when}{loaded}; this job needs {need}{_picture(picture_bytes)} "
        f"(try --mem-limit {_suggest_mib(max(typical, limit + limit // 4))}M or more)"
    )


def _picture(picture_bytes: int) -> str:
    return f", {format_mib(picture_bytes)} of it for the --render picture" if picture_bytes else ""


def _suggest_mib(need_bytes: int) -> int:
    """A round cap above ``need_bytes``: the next multiple of 4 MiB with at least 1 MiB to spare."""
    return 4 * math.ceil((need_bytes + _MIB) / (4 * _MIB))


def _current_soft() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


def _current_vm_bytes() -> int | None:
    return _status_bytes("VmSize:")


def _status_bytes(field: str) -> int | None:
    """A ``kB`` field of /proc/self/status in bytes (None where there is no /proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as handle:
            for line in handle:
                if line.startswith(field):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def peak_address_space_bytes() -> int | None:
    """The most address space this process has mapped (VmPeak): what RLIMIT_AS is compared with."""
    return _status_bytes("VmPeak:")


def peak_rss_bytes() -> int:
    """The largest resident set this process has had (ru_maxrss)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak if sys.platform == "darwin" else peak * 1024


def format_mib(n: int | None) -> str:
    return "unlimited" if n is None else f"{n / (1024 * 1024):.1f} MiB"
