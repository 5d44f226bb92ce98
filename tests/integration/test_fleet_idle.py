"""An operator's fleet waiting for work costs next to no CPU (issue 27: an idle world sleeps).

``fleet-demo --boxes 0 --dashboard`` has nothing to do until the operator
sends a task. Its world used to run the clock as fast as the robots answered
(about 30 simulated seconds a second, a core busy the whole time); now, once
every wheel has rested for a while, the clock runs no faster than the wall
clock. Measured over a real fleet: the simulated time the dashboard reports
against the wall time, and the world process's own CPU time.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import urllib.request
from typing import Any

import psutil

WATCH_S = 3.0


def _state(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url + "api/state", timeout=60) as reply:
        return json.loads(reply.read())  # type: ignore[no-any-return]


def _world(proc: subprocess.Popen[str]) -> psutil.Process:
    for child in psutil.Process(proc.pid).children(recursive=True):
        if "robot.world.server" in " ".join(child.cmdline()):
            return child
    raise AssertionError("expected a world process under fleet-demo, found none")


def _cpu_s(p: psutil.Process) -> float:
    times = p.cpu_times()
    return float(times.user + times.system)


def test_an_idle_operators_fleet_runs_its_clock_no_faster_than_the_wall_clock() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", "from robot.fleet.demo import main; raise SystemExit(main())", "--robots", "2",
         "--boxes", "0", "--dashboard", "127.0.0.1:0", "--view", "plain"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        line = proc.stdout.readline()
        assert line.startswith("dashboard on http://127.0.0.1:"), line
        url = line.split()[-1]
        deadline = time.monotonic() + 120
        while _state(url).get("time_s", 0.0) < 3.0:     # the robots are up and have rested for a while
            assert time.monotonic() < deadline, "expected the fleet's clock to pass 3 s within 2 minutes"
            assert proc.poll() is None, proc.communicate()[1][-3000:]
        world = _world(proc)
        sim0, wall0, cpu0 = _state(url)["time_s"], time.monotonic(), _cpu_s(world)
        while time.monotonic() - wall0 < WATCH_S:        # polling the page as an operator's browser would
            _state(url)
        sim1, wall1, cpu1 = _state(url)["time_s"], time.monotonic(), _cpu_s(world)
        rate = (sim1 - sim0) / (wall1 - wall0)
        assert 0.2 < rate < 1.6, f"expected the idle clock to keep the wall clock's pace, found {rate:.1f}x"
        assert (cpu1 - cpu0) / (wall1 - wall0) < 0.5, f"expected an idle world to sleep, found it used " \
            f"{cpu1 - cpu0:.2f} s of CPU in {wall1 - wall0:.1f} s"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
