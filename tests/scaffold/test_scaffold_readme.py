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


def test_ci_checks_lint_and_types_after_the_tests() -> None:
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    tests = lines.index(readme_commands()["tests"])
    assert "ruff check ." in lines[tests:] and "mypy" in lines[tests:]
    assert not any(line.startswith(("ruff", "mypy")) and "||" in line for line in lines)  # a finding fails CI


def test_main_job_runs_the_forklift_demo() -> None:
    assert "forklift-demo" in readme_commands()["main-job"]


def test_the_clamr_tool_comes_before_nc_which_may_not_be_installed() -> None:
    text = (ROOT / "README.md").read_text()
    tool = text.index("python -m clamr send")
    mentions = [m.start() for m in re.finditer(r"\bnc\b", text)]
    assert mentions, "expected the README to mention nc as an alternative"
    assert tool < min(mentions), "the README shows nc before the CLAMR tool that comes with the install"
    assert "apt-get install -y netcat-openbsd" in text  # and says how to get nc where it is missing


def test_the_readme_says_render_works_after_the_plain_install() -> None:
    text = (ROOT / "README.md").read_text()
    assert "--render run.png" in text and "the plain install is enough" in text
    assert "[render]" not in text
