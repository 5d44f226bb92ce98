"""The memory cap is real: RLIMIT_AS stops allocations beyond it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from robot.caps import DEFAULT_MEM_LIMIT_BYTES, format_mib, parse_size, peak_rss_bytes
from robot.errors import ResourceCapError


@pytest.mark.parametrize(
    ("text", "expected"),
    [("64M", 64 << 20), ("128MiB", 128 << 20), ("1G", 1 << 30), ("33554432", 32 << 20), ("48 mb", 48 << 20)],
)
def test_parse_size(text: str, expected: int) -> None:
    assert parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "64Q", "-5M", "1M"])
def test_parse_size_rejects(text: str) -> None:
    with pytest.raises(ResourceCapError, match="expected"):
        parse_size(text)


def test_default_is_a_korebot_ii() -> None:
    assert DEFAULT_MEM_LIMIT_BYTES == 128 * 1024 * 1024
    assert format_mib(DEFAULT_MEM_LIMIT_BYTES) == "128.0 MiB"


def test_peak_rss_is_plausible() -> None:
    assert 5 << 20 < peak_rss_bytes() < 4 << 30


_PROBE = """
import resource, sys
from robot.caps import apply_memory_cap, parse_size
report = apply_memory_cap(parse_size("64M"))
assert resource.getrlimit(resource.RLIMIT_AS)[0] == 64 << 20, report
try:
    blob = bytearray(100 << 20)
except MemoryError:
    print("refused")
    sys.exit(0)
print("allocated", len(blob))
sys.exit(1)
"""


def test_an_allocation_beyond_the_cap_fails_inside_the_process() -> None:
    done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip() == "refused"


def test_a_cap_below_what_is_already_mapped_is_refused_with_a_reason() -> None:
    # 1 MiB is below what any CPython process has mapped once it runs code.
    probe = "from robot.caps import apply_memory_cap\napply_memory_cap(1 << 20)\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode != 0, done.stdout + done.stderr
    assert "expected a memory limit above what this process already maps" in done.stderr
