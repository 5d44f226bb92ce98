"""Bad command lines are refused with exit status 2 and a message saying what was expected."""

from __future__ import annotations

import subprocess
import sys

import pytest

from robot.cli import build_parser, main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot", *args], capture_output=True, text=True, timeout=60, check=False
    )


def test_no_task_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--map", "forklift"]) == 2
    assert "expected at least one --task" in capsys.readouterr().err


def test_bad_task_text() -> None:
    done = run("--task", "unload robot1", "--mem-limit", "none")
    assert done.returncode == 2
    assert "expected a parenthesised atom" in done.stderr


def test_unknown_map() -> None:
    done = run("--map", "nowhere", "--task", "(unload robot1 block1 node11)", "--mem-limit", "none")
    assert done.returncode == 2
    assert "no bundled map of that name" in done.stderr


def test_bad_mem_limit() -> None:
    done = run("--task", "(unload robot1 block1 node11)", "--mem-limit", "lots")
    assert done.returncode == 2
    assert "expected a size such as 64M" in done.stderr


def test_bad_workstation_address() -> None:
    done = run("--task", "(unload robot1 block1 node11)", "--workstation", "nowhere", "--mem-limit", "none")
    assert done.returncode == 2
    assert "expected HOST:PORT" in done.stderr


def test_task_naming_things_not_on_the_map_fails_the_job_not_the_process() -> None:
    done = run("--task", "(unload robot1 block1 node99)", "--mem-limit", "none", "--view", "quiet")
    assert done.returncode == 1
    assert "failure: task (UNLOAD ROBOT1 BLOCK1 NODE99): NODE99 is not a robot, node or box" in done.stdout
    assert "POBs executed: 0" in done.stdout


def test_help_lists_the_contract_options() -> None:
    text = build_parser().format_help()
    for option in ("--map", "--workstation", "--task", "--mem-limit", "--render", "--listen", "--library"):
        assert option in text
