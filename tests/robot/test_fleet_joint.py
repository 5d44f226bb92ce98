"""Joint planning: the fleet domain's plans agree with the real SHOP2's, and split into each robot's tasks.

The problems in ``data/fleet`` are what :func:`robot.fleet.joint.joint_problem`
writes for the fleet runs the integration tests and the benchmark make;
the ``.plan`` files beside them are SHOP2 2.11's first plans for them (the
oracle, ``third_party/oracle/run-shop2.sh``), recorded once.  The test
compares our planner with those recordings; re-running SHOP2 itself is the
``sbcl``-marked test's job.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import shop
import warehouse_maps as wm
from robot.cpl.fleet_layout import FleetLayout
from robot.errors import FleetError
from robot.fleet.joint import arrival_signal, joint_problem, split_plan
from robot.lpl.onboard import problem_text
from robot.world.truck import manifest

DATA = Path(__file__).parent / "data" / "fleet"
REPO = Path(__file__).resolve().parents[2]
DOMAIN = REPO / "shop" / "domains" / "fleet.lisp"
WAREHOUSE = wm.load_map("warehouse")
PROBLEMS = sorted(p.stem for p in DATA.glob("*.lisp"))
JOINT = {"joint-r1-b3-s1": (1, 3, 1), "joint-r2-b4-s1": (2, 4, 1), "joint-r3-b6-s1": (3, 6, 1),
         "joint-r4-b8-s2": (4, 8, 2)}


def _third_party() -> Path:
    if "SHOP2_THIRD_PARTY" in os.environ:
        return Path(os.environ["SHOP2_THIRD_PARTY"])
    if "SHOP2_HOME" in os.environ:
        return Path(os.environ["SHOP2_HOME"]).parent
    return REPO.parent / "shared" / "third_party"


ORACLE = _third_party() / "oracle" / "run-shop2.sh"


def recorded(name: str) -> list[str]:
    return (DATA / f"{name}.plan").read_text().splitlines()


def ours(name: str) -> list[str]:
    domain = shop.read_domain(DOMAIN)
    problem = shop.read_problems((DATA / f"{name}.lisp").read_text())[name.upper()]
    result = shop.find_plans(domain, problem)
    assert result.plans, f"no plan for {name}"
    return [shop.format_term(step).upper() for step in result.plans[0].steps]


def test_every_problem_has_a_recorded_plan() -> None:
    assert set(PROBLEMS) == {"deliver-robot2", *JOINT}
    assert all((DATA / f"{name}.plan").exists() for name in PROBLEMS)


@pytest.mark.parametrize("name", PROBLEMS)
def test_our_planner_finds_shop2s_plan(name: str) -> None:
    assert ours(name) == recorded(name)


@pytest.mark.parametrize("name", sorted(JOINT))
def test_the_recorded_problems_are_what_the_coordinator_asks(name: str) -> None:
    robots, boxes, seed = JOINT[name]
    state, tasks = joint_problem(FleetLayout.of(WAREHOUSE, robots), manifest(WAREHOUSE, boxes, seed))
    asked = shop.read_problems(problem_text("fleet", name, state, tasks))[name.upper()]
    stored = shop.read_problems((DATA / f"{name}.lisp").read_text())[name.upper()]
    assert asked.state == stored.state and asked.tasks == stored.tasks


@pytest.mark.sbcl
@pytest.mark.skipif(shutil.which("sbcl") is None or not ORACLE.exists(),
                    reason="the SHOP2 oracle needs sbcl and the shared third_party folder (SHOP2_HOME)")
def test_the_recordings_are_still_what_shop2_finds() -> None:
    for name in ("deliver-robot2", "joint-r2-b4-s1"):
        done = subprocess.run([str(ORACLE), str(DOMAIN), str(DATA / f"{name}.lisp"), name],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-500:]
        assert done.stdout.splitlines() == recorded(name)


def test_the_plan_splits_into_one_task_per_box_with_its_arrival_to_wait_for() -> None:
    layout = FleetLayout.of(WAREHOUSE, 3)
    boxes = manifest(WAREHOUSE, 6, 1)
    first_at = {}
    for box, node in boxes:
        first_at.setdefault(node, box)
    queued = {box: first_at[node] != box for box, node in boxes}
    steps = [tuple(line[1:-1].split()) for line in recorded("joint-r3-b6-s1")]
    parts = split_plan(steps, layout, queued)
    assert sorted(parts) == ["robot1", "robot2", "robot3"]
    tasks = sorted((t for ts in parts.values() for t in ts), key=lambda t: t.index)
    assert [t.box for t in tasks] == [f"box{i}" for i in range(1, 7)]        # the truck's order
    assert sum(len(t.steps) for t in tasks) == len(steps)
    first = tasks[0]
    assert (first.robot, first.source, first.target, first.after) == ("robot2", "n66", "n61", None)
    assert first.task == ("DELIVER", "ROBOT2", "BOX1", "N61", "N60")
    box5 = next(t for t in tasks if t.box == "box5")
    assert box5.after == arrival_signal("box5") == "arrived-box5" and box5.source == "n66"
    for robot, own in parts.items():
        assert [t.index for t in own] == sorted(t.index for t in own)          # each robot in plan order
        assert all(t.steps[0][2] == layout.homes[robot].upper() for t in own)   # from home ...
        assert all(t.steps[-1][3] == layout.homes[robot].upper() for t in own)  # ... back home


def test_a_plan_that_leaves_a_robot_away_from_home_is_refused() -> None:
    layout = FleetLayout.of(WAREHOUSE, 1)
    with pytest.raises(FleetError, match="end at its robot's home"):
        split_plan([("!MOVE", "ROBOT1", "N00", "N06"), ("!PICKUP", "ROBOT1", "BOX1")], layout, {})
    with pytest.raises(FleetError, match="robot7, which is not in the fleet"):
        split_plan([("!MOVE", "ROBOT7", "N00", "N06")], layout, {})
    with pytest.raises(FleetError, match="room for 17 boxes"):
        joint_problem(layout, [(f"box{i}", "n06") for i in range(17)])
