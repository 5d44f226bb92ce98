"""The benchmarks say only what concerns the run that was asked for."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOAD = ROOT / "benchmarks" / "workstation_load.py"


def load_benchmark(tmp_path: Path, backends: str) -> subprocess.CompletedProcess[str]:
    # No SBCL here, whatever this machine has: SHOP2_HOME names an empty directory.
    env = dict(os.environ, SHOP2_HOME=str(tmp_path))
    return subprocess.run(
        [sys.executable, str(LOAD), "--backends", backends, "--duration", "0.2", "--connections", "1",
         "--problems", "forklift"],
        capture_output=True, text=True, timeout=300, cwd=ROOT, env=env, check=False,
    )


@pytest.mark.parametrize(("backends", "note"), [
    ("embedded", None),
    ("embedded,sbcl-pool", "SBCL backends skipped (sbcl-pool): "),
])
def test_the_load_benchmark_mentions_sbcl_only_when_asked_for_it(tmp_path: Path, backends: str,
                                                                 note: str | None) -> None:
    done = load_benchmark(tmp_path, backends)
    assert done.returncode == 0, done.stdout + done.stderr
    skipped = [line for line in done.stdout.splitlines() if "skipped" in line]
    if note is None:
        assert skipped == [], done.stdout
    else:
        assert len(skipped) == 1 and skipped[0].startswith(note), done.stdout
    assert "embedded" in done.stdout
