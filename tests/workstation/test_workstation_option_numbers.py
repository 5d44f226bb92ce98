"""Numeric options that would make no sense are refused by the real CLI: one line, exit 2.

Each case names the option and what it expected. Before this, ``--queue -1``, ``--max-line-bytes 0``
and ``--rate 0`` were accepted silently (and ``--pool-size 0`` fell back to ``--concurrency`` unseen).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

CASES = [
    (["--queue", "-1"], "expected --queue to be 0 (no waiting) or more requests, found -1"),
    (["--max-line-bytes", "0"], "expected --max-line-bytes to be at least 1 byte, found 0"),
    (["--rate", "0"], "expected --rate to be a positive number of messages a second, found 0"),
    (["--rate", "nan"], "expected --rate to be a positive number of messages a second, found nan"),
    (["--burst", "-1"], "expected --burst to be 0 or more messages, found -1"),
    (["--timeout", "inf"], "expected --timeout to be a positive number of seconds, found inf"),
    (["--idle-timeout", "0"], "expected --idle-timeout to be a positive number of seconds, found 0"),
    (["--line-deadline", "nan"], "expected --line-deadline to be a positive number of seconds, found nan"),
    (["--shutdown-grace", "-1"], "expected --shutdown-grace to be 0 or more, found -1"),
    (["--inline-ms", "nan"], "expected --inline-ms to be 0 or more, found nan"),
    (["--dynamic-space-mb", "0"], "expected --dynamic-space-mb to be at least 1 MB, found 0"),
    (["--pool-size", "0"], "expected --pool-size of at least 1, found 0"),
    (["--concurrency", "0"], "expected --concurrency (or --pool-size) of at least 1, found 0"),
]


@pytest.mark.parametrize(("args", "expected"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_senseless_number_is_one_line_and_exit_2(args: list[str], expected: str) -> None:
    done = subprocess.run([sys.executable, "-m", "workstation", "--port", "0", "--quiet", *args],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert done.stderr == f"workstation: {expected}\n", done.stderr
    assert "listening on" not in done.stdout
