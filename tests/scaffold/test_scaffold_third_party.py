"""The tests find SHOP2 the way users point at it, and a skip says which variable to set.

The suite is collected in a copy of ``tests/`` with nothing beside it (no
``../shared``), as in a fresh clone, and its skips are read back from
pytest's own report (``--setup-plan`` evaluates every skip without running
a test).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from shared_dirs import EXAMPLES, SHOP2_HOME, missing

ROOT = Path(__file__).resolve().parents[2]
CAN_SKIP = re.compile(r"skip|needs_")
SKIPPED = re.compile(r"^SKIPPED \[(\d+)\] (\S+?):\d+: (.*)$")
# What a skip may tell the reader to do: set one of the variables the README lists, or install a program.
REMEDIES = ("SHOP2_HOME", "SHOP2_THIRD_PARTY", "apt-get install")


def lonely_copy(tmp_path: Path) -> Path:
    """The tests, the pytest settings and what tests read at import (README, benchmarks), with no ``shared/`` beside."""
    copy = tmp_path / "clone"
    skip = shutil.ignore_patterns("__pycache__", "*.fullplan")
    shutil.copytree(ROOT / "tests", copy / "tests", ignore=skip)
    shutil.copytree(ROOT / "benchmarks", copy / "benchmarks", ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, copy / name)
    return copy


def skips(copy: Path, **env: str) -> list[tuple[int, str, str]]:
    """(count, file, reason) for every skip pytest reports in ``copy`` with these SHOP2 variables."""
    child_env = {k: v for k, v in os.environ.items() if k not in ("SHOP2_HOME", "SHOP2_THIRD_PARTY")}
    child_env.update(env, PYTHONPATH=str(ROOT))
    # Only the modules that can skip at all (collecting the whole suite twice would double this test's time).
    skippers = sorted(str(f.relative_to(copy)) for f in (copy / "tests").rglob("test_*.py")
                      if f.name != Path(__file__).name and CAN_SKIP.search(f.read_text()))
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--setup-plan", "-rs", "-q", "-p", "no:cacheprovider", "-p", "no:xdist",
         *skippers],
        cwd=copy, env=child_env, capture_output=True, text=True, timeout=300, check=False,
    )
    assert done.returncode in (0, 5), done.stdout[-3000:] + done.stderr[-3000:]
    found = [SKIPPED.match(line) for line in done.stdout.splitlines()]
    return [(int(m.group(1)), m.group(2), m.group(3)) for m in found if m]


def test_every_skip_says_which_variable_to_set(tmp_path: Path) -> None:
    empty = tmp_path / "nothing-here"
    empty.mkdir()
    found = skips(lonely_copy(tmp_path), SHOP2_HOME=str(empty / "shop2"))
    assert sum(n for n, _, _ in found) > 200, "expected the SHOP2 suites to be skipped with nothing to run on"
    unhelpful = sorted({reason for _, _, reason in found if not any(r in reason for r in REMEDIES)})
    assert unhelpful == []


@pytest.mark.skipif(not EXAMPLES.is_dir(), reason=missing("SHOP2's examples", EXAMPLES))
def test_shop2_home_alone_finds_the_suites_the_oracle_and_the_paper(tmp_path: Path) -> None:
    found = skips(lonely_copy(tmp_path), SHOP2_HOME=str(SHOP2_HOME))
    not_found = [(n, file, reason) for n, file, reason in found if "not found" in reason]
    assert not_found == []
