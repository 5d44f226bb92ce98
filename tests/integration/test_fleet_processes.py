"""A fleet over loopback with real processes: the world, the workstation and one process per robot.

Each run is a real ``fleet-demo`` (or ``python -m robot.fleet`` for the
options fleet-demo does not have, or the runner's API for scenarios of
tasks given directly).  What is checked comes from what the run prints:
the summary, and the plain view's lines (tasks, deliveries, waits, leases).
"""

from __future__ import annotations

import asyncio
import re
import signal
import subprocess
import sys

import psutil
import pytest

from clamr import Performative, request
from robot.fleet.coordinator import Coordinator
from robot.fleet.hub import FleetHub
from robot.fleet.runner import FleetConfig, FleetResult, run_fleet

SUMMARY = re.compile(r"^boxes delivered: (\d+)/(\d+)\nrobot-robot contacts: (\d+)\ndeadlocks: (\d+)\n"
                     r"simulated time: ([\d.]+) s\n", re.M)


def fleet(*args: str, module: bool = False, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "robot.fleet"] if module else [sys.executable, "-c",
                                                                   "from robot.fleet.demo import main; "
                                                                   "raise SystemExit(main())"]
    return subprocess.run([*command, "--view", "plain", *args], capture_output=True, text=True, timeout=timeout,
                          check=False)


def summary(out: str) -> tuple[int, int, int, int, float]:
    match = SUMMARY.search(out)
    assert match, out
    d, m, c, k, s = match.groups()
    return int(d), int(m), int(c), int(k), float(s)


def shelves_assigned(view: str) -> dict[str, str]:
    """Box -> the shelf place its task names (the coordinator's 'tN: boxK from A to B' lines)."""
    return {m.group(1): m.group(2) for m in re.finditer(r"\bt\d+: (box\d+) from n\d+ to (n\d+)", view)}


def shelves_reached(view: str) -> dict[str, str]:
    return {m.group(1): m.group(2) for m in re.finditer(r"(box\d+) delivered on (n\d+)", view)}


@pytest.mark.parametrize("planning", ["individual", "joint"])
def test_two_robots_deliver_four_boxes(planning: str) -> None:
    if planning == "individual":
        done = fleet("--robots", "2", "--boxes", "4")          # fleet-demo itself
    else:
        done = fleet("--robots", "2", "--boxes", "4", "--planning", "joint", module=True)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    delivered, boxes, contacts, deadlocks, sim_s = summary(done.stdout)
    assert (delivered, boxes, contacts, deadlocks) == (4, 4, 0, 0)
    assert sim_s < 200.0      # about 85 s; slower when a loaded machine keeps the coordinator waiting
    assigned, reached = shelves_assigned(done.stderr), shelves_reached(done.stderr)
    assert len(assigned) == 4 and reached == assigned          # every box on its shelf
    lines = done.stdout.splitlines()
    robot_lines = lines[lines.index(f"simulated time: {sim_s:.1f} s") + 1:][:2]
    for rid, line in zip(("robot1", "robot2"), robot_lines):
        assert re.fullmatch(rf"{rid}: tasks done 2, distance [\d.]+ m, waits \d+ \([\d.]+ s\)", line), line
    assert f"{planning} planning" in done.stdout
    assert re.search(r"^robots' peak RSS: robot1 [\d.]+ MiB, robot2 [\d.]+ MiB \(address-space cap 128.0 MiB each\)$",
                     done.stdout, re.M), done.stdout


def test_three_robots_six_boxes_one_killed_midway() -> None:
    # At 10 s robot2 is on its way to box1 (awarded within the first seconds, picked up after 17 s).
    done = fleet("--robots", "3", "--boxes", "6", "--kill", "robot2@10")
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    delivered, boxes, _contacts, deadlocks, _sim_s = summary(done.stdout)
    assert (delivered, boxes, deadlocks) == (6, 6, 0)
    view = done.stderr
    kill = re.search(r"\[ *([\d.]+) s\] robot2 killed \(SIGKILL\)", view)
    lapse = re.search(r"robot2's lease lapsed at ([\d.]+) s \(last heard at ([\d.]+) s\): released (.+)", view)
    assert kill and lapse, view
    assert float(kill.group(1)) >= 10.0
    assert float(lapse.group(1)) - float(lapse.group(2)) >= 4.9      # the lease: 5 s of simulated silence
    held = lapse.group(3).split()
    assert "n60" in held and "n66" in held                            # its home and the route to box1
    # What happened, in the coordinator's words: the world lost its link (no operator lifted anything).
    assert re.search(r"the world lost robot2's link and took it off the floor at n\d\d", view), view
    assert "operator lifted" not in view
    # Its task is announced again, done by another robot, and every box still reaches its shelf.
    task = re.search(r"(t\d+) awarded to robot2", view)
    assert task
    tid = task.group(1)
    assert re.search(rf"round \d+: .*{tid}.* \(.*{tid}.* re-announced\)", view), view
    redone = re.search(rf"{tid} done by (robot\d)", view)
    assert redone and redone.group(1) != "robot2"
    assert shelves_reached(view) == shelves_assigned(view)
    assert re.search(r"^robot2: tasks done 0, distance [\d.]+ m, waits \d+ \([\d.]+ s\), killed at [\d.]+ s, "
                     r"lease lapsed at [\d.]+ s$", done.stdout, re.M), done.stdout


def _scenario(tasks: dict[str, list[tuple[str, ...]]], reserve: bool = True) -> FleetResult:
    config = FleetConfig(robots=len(tasks), boxes=0, scenario=tasks, reserve=reserve, view="quiet",
                         stall_s=30.0, sim_limit_s=200.0, wall_limit_s=240.0)
    return asyncio.run(run_fleet(config))


#: robot1 (home n00) goes east along the south aisle, robot2 (home n60) west: one track, n20-n40, both ways.
HEAD_ON = {"robot1": [("GOTO", "ROBOT1", "N41")], "robot2": [("GOTO", "ROBOT2", "N21")]}
#: Three robots through the junction n23 and home again (one job each, one route reserved): robot1 east
#: along row 3, robot2 west along it, robot3 north across it.
JUNCTION = {"robot1": [("GOTO", "ROBOT1", "N43"), ("GOTO", "ROBOT1", "N00")],
            "robot2": [("GOTO", "ROBOT2", "N03"), ("GOTO", "ROBOT2", "N60")],
            "robot3": [("GOTO", "ROBOT3", "N24"), ("GOTO", "ROBOT3", "N20")]}


def test_head_on_on_one_track_is_resolved_without_contact() -> None:
    result = _scenario(HEAD_ON)
    assert result.ok, result.events[-20:]
    assert result.contacts == 0 and result.deadlocks == 0
    lines = "\n".join(result.events)
    assert re.search(r"robot\d waits for robot\d \(.*n20~n40.*\)", lines), lines      # one waited for the other
    assert sum(r.waits for r in result.robots.values()) == 1
    assert all(r.stops == 0 for r in result.robots.values())        # they never had to stop for each other


def test_without_reservations_they_meet_head_on() -> None:
    """The control: the same routes with reservations off; the robots run into each other on the track."""
    result = _scenario(HEAD_ON, reserve=False)
    assert sum(r.stops for r in result.robots.values()) + result.contacts > 0, result.events[-20:]


def test_junction_is_crossed_one_by_one_without_contact_or_deadlock() -> None:
    result = _scenario(JUNCTION)
    assert result.ok, result.events[-20:]
    assert result.contacts == 0 and result.deadlocks == 0
    assert sum(r.waits for r in result.robots.values()) >= 2       # the junction is shared by all three
    assert all(r.stops == 0 for r in result.robots.values())


def test_an_operators_cancel_ends_a_wait_and_gives_the_route_back() -> None:
    """Head-on, one robot waits for the track; CANCEL (through the coordinator) ends its job where it stands."""
    seen: dict[str, object] = {}

    async def operator(hub: FleetHub, coordinator: Coordinator) -> None:
        snapshots = hub.subscribe(size=64)
        waiter = None
        while waiter is None:                       # each world snapshot: has a robot started to wait?
            await snapshots.get()
            waiter = next((m.group(1) for e in hub.events if (m := re.search(r"(robot\d) waits for", e))), None)
        seen["waiter"] = waiter
        seen["replies"] = await coordinator.ask(waiter, request("CANCEL", id="op-1", sender="operator"))
        while coordinator.table.holds(waiter) != {coordinator.table.standing[waiter]}:
            await snapshots.get()                   # until the coordinator has read its RELEASE
        seen["holds"] = sorted(coordinator.table.holds(waiter))

    config = FleetConfig(robots=2, boxes=0, scenario=HEAD_ON, view="quiet", stall_s=30.0, sim_limit_s=200.0,
                         wall_limit_s=240.0)
    result = asyncio.run(run_fleet(config, operator))
    lines = "\n".join(result.events)
    assert result.ok, lines[-3000:]                 # the scenario ends: one task done, one cancelled
    waiter = seen["waiter"]
    assert isinstance(waiter, str)
    replies = seen["replies"]
    assert isinstance(replies, list)
    assert [r.performative for r in replies] == [Performative.ACK_LEDGE, Performative.INFORM], replies
    assert replies[-1].action_name == "CANCEL" and str(replies[-1].param("status")).lower() == "done"
    assert f"{waiter} withdrew its reservation" in lines
    assert re.search(rf"t\d+ cancelled at {waiter}: cancelled by REQUEST :action CANCEL from operator", lines), lines
    assert seen["holds"] == [HOME[waiter]]          # all it keeps is the node it stands on: home
    assert result.robots[waiter].distance_m < 0.05   # it never drove onto the track
    assert result.contacts == 0 and result.deadlocks == 0
    other = next(r for r in result.robots if r != waiter)
    assert re.search(rf"t\d+ done by {other}", lines)


#: The homes the warehouse map gives the first two robots.
HOME = {"robot1": "n00", "robot2": "n60"}


def _children(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def test_ctrl_c_stops_every_process_of_the_fleet() -> None:
    proc = subprocess.Popen([sys.executable, "-c", "from robot.fleet.demo import main; raise SystemExit(main())",
                             "--robots", "2", "--boxes", "4", "--view", "plain", "--realtime", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:                  # wait on the run's own words, not on a clock
        seen.append(line)
        if "the world started" in line:
            break
    children = _children(proc.pid)
    assert len(children) >= 4, seen            # workstation, world, two robots
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted; every process of the fleet stopped" in err
    assert "Traceback" not in err
    gone, alive = psutil.wait_procs(children, timeout=10)
    assert alive == [], [p.pid for p in alive]


def test_a_finished_run_leaves_no_child_behind() -> None:
    proc = subprocess.Popen([sys.executable, "-c", "from robot.fleet.demo import main; raise SystemExit(main())",
                             "--robots", "1", "--boxes", "1", "--view", "plain"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    children: list[psutil.Process] = []
    for line in proc.stderr:
        if "the world started" in line:
            children = _children(proc.pid)
            break
    out, _err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "boxes delivered: 1/1" in out
    assert len(children) >= 3
    assert [p.pid for p in children if p.is_running()] == []   # reaped before the runner exited


@pytest.mark.parametrize(("args", "message"), [
    (["--robots", "5", "--boxes", "4"], "expected 1 to 4 robots (it has that many homes), found 5"),
    (["--robots", "2", "--boxes", "17"], "expected 1 to 16 boxes (its free shelf places), found 17"),
    (["--robots", "2", "--boxes", "4", "--kill", "robot3@10"], "--kill: expected one of robot1, robot2, found robot3"),
    (["--robots", "2", "--boxes", "4", "--kill", "robot2"], "expected ROBOT@SIM_SECONDS such as robot2@40"),
    (["--robots", "0", "--boxes", "4"], "expected a whole number of at least 1, found '0'"),
])
def test_bad_input_is_refused_before_anything_starts(args: list[str], message: str) -> None:
    done = fleet(*args, timeout=60)
    assert done.returncode == 2
    assert message in done.stderr and "Traceback" not in done.stderr


def test_an_operators_stalled_fleet_raises_an_alert_and_keeps_running() -> None:
    """robot2 waits for n40, where robot1 stands idle: no truck run would end it, but an operator can.

    A truck or scenario run that stalls is ended (nobody could mend it); an operator's fleet gets a
    ``stalled`` alert naming the robot that waits, keeps running, and the operator's cancel then frees it.
    """
    seen: dict[str, object] = {}

    async def operator(hub: FleetHub, coordinator: Coordinator) -> None:
        snapshots = hub.subscribe(size=64)
        while not (coordinator.began and len(coordinator.live()) == 2):
            await snapshots.get()                   # the world has started with both robots in
        first = await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N40")])
        await coordinator.until(lambda: first.task.state == "done")
        second = await coordinator.dispatch("robot2", [("GOTO", "ROBOT2", "N40")])
        while not any(f["kind"] == "stalled" for f in coordinator.failures):
            await snapshots.get()                   # each world snapshot: has the watchdog spoken?
        seen["alert"] = next(f for f in coordinator.failures if f["kind"] == "stalled")
        seen["state"] = second.task.state
        replies = await coordinator.ask("robot2", request("CANCEL", id="op-1", sender="operator"))
        seen["cancel"] = str(replies[-1].param("status")).lower()
        await coordinator.until(lambda: second.task.state == "cancelled")
        seen["done"] = True

    async def run() -> None:
        config = FleetConfig(robots=2, boxes=0, operator=True, view="quiet", stall_s=5.0)
        fleet = asyncio.ensure_future(run_fleet(config, operator))
        while "done" not in seen:
            assert not fleet.done(), f"the operator's fleet ended: {fleet.result().events[-20:]}"
            await asyncio.wait({fleet}, timeout=0.5)    # the run goes on; the attachment reports through seen
        fleet.cancel()                                  # as Ctrl-C would: every child stopped on the way out
        await asyncio.gather(fleet, return_exceptions=True)

    asyncio.run(run())
    alert = seen["alert"]
    assert isinstance(alert, dict)
    assert alert["robot"] == "robot2", alert
    assert alert["text"].startswith("fleet stalled: no robot moved and no box came to rest for 5 s (robot2 "
                                    "waiting)"), alert
    assert seen["state"] in ("awarded", "in-progress"), seen
    assert seen["cancel"] == "done", seen
