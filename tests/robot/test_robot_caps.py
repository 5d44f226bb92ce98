"""The memory cap is real: RLIMIT_AS stops allocations beyond it."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot.caps import (
    DEFAULT_MEM_LIMIT_BYTES,
    EXIT_OUT_OF_MEMORY,
    CapReport,
    format_mib,
    parse_size,
    peak_rss_bytes,
    ran_out_message,
)
from robot.errors import ResourceCapError
from workstation import start_workstation_process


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


# --- A cap too small for the job: one line saying so and about what it needs, never a traceback.

TASK = "(unload robot1 block1 node11)"


@pytest.fixture(scope="module")
def ws_address() -> Iterator[str]:
    with start_workstation_process(["--planner", "embedded", "--quiet"]) as proc:
        yield proc.address


def run_capped(address: str, cap: str, *more: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot", "--map", "forklift", "--workstation", address, "--task", TASK,
         "--view", "quiet", "--mem-limit", cap, *more],
        capture_output=True, text=True, timeout=120, check=False,
    )


def the_one_line(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == EXIT_OUT_OF_MEMORY, done.stdout + done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("robot: error: the memory cap of ") and "is too small for this job" in lines[0]
    return lines[0]


def needed_mib(line: str) -> float:
    match = re.search(r"needs about ([\d.]+) MiB", line)
    assert match, line
    return float(match.group(1))


@pytest.mark.parametrize("cap", ["16M", "20M", "25M", "30M"])
def test_a_cap_below_the_code_is_refused_in_one_line_with_the_need(ws_address: str, cap: str) -> None:
    line = the_one_line(run_capped(ws_address, cap))
    assert "the robot's code alone maps" in line
    assert needed_mib(line) > float(cap[:-1])


def test_the_advised_cap_is_the_need_in_whole_mib_and_it_works(ws_address: str) -> None:
    line = the_one_line(run_capped(ws_address, "16M"))
    advice = re.search(r"try --mem-limit (\d+)M or more", line)
    assert advice, line
    assert int(advice.group(1)) == math.ceil(needed_mib(line)), line    # not rounded up to 4 MiB on top
    done = run_capped(ws_address, f"{advice.group(1)}M")
    assert done.returncode == 0, done.stderr
    assert "=== job 1 done" in done.stdout


def test_a_cap_that_cannot_hold_the_picture_is_refused_before_the_job_and_its_advice_works(
    ws_address: str, tmp_path: Path,
) -> None:
    png = str(tmp_path / "run.png")
    code_mib = float(re.findall(r"alone maps ([\d.]+) MiB", the_one_line(run_capped(ws_address, "16M")))[0])
    # 1 MiB above the loaded code: the job may just fit, but the picture's
    # canvas (3.2 MiB for the forklift map) cannot: refused before the job starts.
    line = the_one_line(run_capped(ws_address, f"{code_mib + 1:.2f}M", "--render", png))
    assert "MiB of it for the --render picture" in line and "the robot's code alone maps" in line
    advice = re.search(r"try --mem-limit (\d+M)", line)
    assert advice, line
    done = run_capped(ws_address, advice.group(1), "--render", png)
    assert done.returncode == 0, done.stderr
    assert "=== job 1 done" in done.stdout and done.stderr.strip() == f"rendered {png}"


def test_running_out_while_running_is_worded_with_the_need_and_a_cap_that_holds_it() -> None:
    mib = 1 << 20
    cap = CapReport(requested_bytes=40 * mib, soft_bytes=40 * mib, mapped_bytes=39 * mib)
    line = ran_out_message(cap, "while running", picture_bytes=3 * mib)
    assert line.startswith("the memory cap of 40.0 MiB is too small for this job: the robot ran out of memory "
                           "while running (its code maps 39.0 MiB)")
    assert "needs about 44.0 MiB, 3.0 MiB of it for the --render picture" in line
    assert "try --mem-limit 52M or more" in line  # a quarter above the cap it had, when that is more
    # A job that ran out above its typical need is told to go higher than the cap it had.
    roomy = CapReport(requested_bytes=80 * mib, soft_bytes=80 * mib, mapped_bytes=39 * mib)
    assert "needs more than 80.0 MiB (try --mem-limit 104M or more)" in ran_out_message(roomy, "while running")
