"""Every command ends quietly when its stdout's reader has gone (``... | head``).

Each command runs as a real child process whose stdout is a real pipe with
no reader left: the first line it prints fails as it would after ``head``
exits.  It must stop at once with status 141 (what a shell reports for a
tool stopped by a closed pipe), saying nothing: no traceback, no
"Exception ignored" from the interpreter's last flush.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "shop" / "domains" / "forklift.lisp"
PROBLEM = ROOT / "shop" / "domains" / "forklift-example.lisp"
CLAMR_LOG = (b"(REQUEST :sender robot1 :id r1-7 :action PLAN)\n"
             b"(ACK-LEDGE :sender workstation :id ws-1 :in-reply-to r1-7)\n")

COMMANDS = {
    "shop": ["-m", "shop", str(DOMAIN), str(PROBLEM), "--format", "json", "--tree"],
    "workstation": ["-m", "workstation", "--host", "127.0.0.1", "--port", "0", "--quiet"],
    # The first line is "robot listening on ..." (with --listen), long before the job.
    "robot": ["-m", "robot", "--map", "forklift", "--listen", "127.0.0.1:0", "--task",
              "(unload robot1 block1 node11)", "--onboard-fallback", "--workstation", "127.0.0.1:9",
              "--give-up-after", "0", "--view", "quiet", "--mem-limit", "none"],
    "clamr": ["-m", "clamr", "watch"],
    "forklift-demo": ["-m", "robot.demo", "--view", "quiet"],
}


def run_into_a_closed_pipe(args: list[str], stdin: bytes = b"") -> subprocess.CompletedProcess[bytes]:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the command prints anything
    try:
        return subprocess.run([sys.executable, *args], input=stdin, stdout=write_end, stderr=subprocess.PIPE,
                              cwd=ROOT, timeout=120, check=False)
    finally:
        os.close(write_end)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_output_into_a_closed_pipe_ends_quietly(name: str) -> None:
    done = run_into_a_closed_pipe(COMMANDS[name], CLAMR_LOG if name == "clamr" else b"")
    assert done.stderr.decode() == ""
    assert done.returncode == 141
