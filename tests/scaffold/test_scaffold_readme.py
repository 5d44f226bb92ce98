"""The README's two commands are the ones CI and newcomers really run."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> dict[str, str]:
    """Commands follow the markers `<!-- main-job -->` and `<!-- tests -->`."""
    text = (ROOT / "README.md").read_text()
    found = {}
    for marker in ("main-job", "tests"):
        match = re.search(rf"<!-- {marker} -->\s*```(?:sh|bash|console)?\n(.+?)\n```", text, re.S)
        assert match, f"README.md has no command after <!-- {marker} -->"
        found[marker] = match.group(1).strip()
    return found


def test_ci_runs_exactly_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    assert readme_commands()["tests"] in ci.splitlines()


def test_main_job_runs_the_forklift_demo() -> None:
    assert "forklift-demo" in readme_commands()["main-job"]
