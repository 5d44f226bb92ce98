"""A ``--timeout`` shorter than the planner's clock-check interval is still applied.

The embedded planner looks at its clock every 32 nodes, so the forklift plan (a handful of nodes)
never saw a 0.1 ms limit and came back as a plan. A real workstation process and ``clamr send``.
"""

from __future__ import annotations

import subprocess
import sys

from workstation import start_workstation_process

REQUEST = ("(REQUEST :id r1-7 :sender robot1 :action PLAN :params (:domain forklift :problem p :state "
           "((free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1)) "
           ":tasks ((unload robot1 block1 node11))))")


def _send(args: list[str]) -> subprocess.CompletedProcess[str]:
    with start_workstation_process(["--quiet", *args]) as ws:
        return subprocess.run([sys.executable, "-m", "clamr", "send", ws.address, REQUEST, "--timeout", "60"],
                              capture_output=True, text=True, timeout=120, check=False)


def test_a_tenth_of_a_millisecond_is_a_timeout() -> None:
    done = _send(["--timeout", "0.0001"])
    assert ":code timeout" in done.stdout, (done.stdout, done.stderr[-2000:])
    assert "expected a plan within 0.0001 s, found one only after" in done.stdout, done.stdout
    assert ":action PLAN :params" not in done.stdout.split("FAILURE")[-1]


def test_the_default_timeout_still_plans() -> None:
    done = _send([])
    assert ":in-reply-to r1-7 :action PLAN :params (:steps 4" in done.stdout, (done.stdout, done.stderr[-2000:])
