"""A port that cannot be listened on, or an option out of range, is one line and exit 2 that names the option.

Real commands as child processes, a real socket holding the port.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest


@pytest.fixture
def held_port() -> Iterator[int]:
    """A loopback port some other program already listens on."""
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        yield holder.getsockname()[1]


def one_line_error(*command: str) -> str:
    done = subprocess.run([sys.executable, *command], capture_output=True, text=True, timeout=120, check=False,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 2, done.stderr[-3000:]
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr[-3000:]
    return lines[0]


def test_a_robot_whose_listen_port_is_taken_says_so_in_one_line(held_port: int) -> None:
    line = one_line_error("-m", "robot", "--serve", "--listen", f"127.0.0.1:{held_port}", "--view", "quiet",
                          "--mem-limit", "none")
    assert line == (f"robot: error: cannot listen on 127.0.0.1:{held_port}: the port is already in use; stop what "
                    f"holds it, choose another --listen port, or give --listen 127.0.0.1:0 to take a free one")


def test_a_workstation_port_out_of_range_is_one_line() -> None:
    assert one_line_error("-m", "workstation", "--port", "99999") == (
        "workstation: error: --port: expected a TCP port number from 0 to 65535 (0 picks a free one), found 99999")


def test_clamr_listen_on_a_taken_port_is_one_line(held_port: int) -> None:
    assert one_line_error("-m", "clamr", "listen", "--port", str(held_port)) == (
        f"clamr: cannot listen on 127.0.0.1:{held_port}: the port is already in use; stop what holds it, "
        f"choose another --port, or give --port 0 to take a free one")


def test_clamr_ports_out_of_range_are_one_line() -> None:
    assert one_line_error("-m", "clamr", "listen", "--port", "70000") == (
        "clamr: --port: expected a TCP port number from 0 to 65535 (0 picks a free one), found 70000")
    assert one_line_error("-m", "clamr", "send", "127.0.0.1:99999", "(INFORM :sender me)") == (
        "clamr: HOST:PORT: expected a TCP port number from 1 to 65535, found 99999")


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--realtime", "-1", "--realtime: expected a positive factor, found -1"),
    ("--reply-timeout", "0", "--reply-timeout: expected a positive number of seconds, found 0"),
    ("--give-up-after", "-2", "--give-up-after: expected a number of seconds, 0 or more, found -2"),
])
def test_a_robot_number_option_out_of_range_is_one_line(option: str, value: str, expected: str) -> None:
    line = one_line_error("-m", "robot", "--serve", "--idle-exit", "0", "--view", "quiet", "--mem-limit", "none",
                          option, value)
    assert line == f"robot: error: {expected}"


@pytest.mark.parametrize("command", [["-m", "robot", "--task", "(unload robot1 block1 node11)",
                                      "--workstation", "127.0.0.1:1", "--view", "quiet", "--mem-limit", "none"],
                                     ["-m", "robot.fleet.demo", "--robots", "1", "--boxes", "1", "--view", "quiet"]],
                         ids=["robot", "fleet-demo"])
def test_render_into_a_missing_folder_is_one_line_and_makes_no_folder(tmp_path: Path, command: list[str]) -> None:
    target = tmp_path / "no" / "such" / "run.png"
    line = one_line_error(*command, "--render", str(target))
    assert line.endswith(f"error: cannot write the picture --render {target}: there is no folder {target.parent}; "
                         f"make it first, or name a file in a folder that exists")
    assert not (tmp_path / "no").exists()
