"""Joint planning: one plan for the whole fleet, and its parts for each robot.

:func:`joint_problem` writes the state the ``fleet`` domain's
``(deliver-all)`` plans from (shop/domains/fleet.lisp explains each fact):
the robots at home, the boxes the truck has put on the ramp, the boxes still
on the truck (each ``behind`` the box whose place it will take), the free
shelf places, and the track distances between homes, ramp and shelves.

:func:`split_plan` cuts the plan that comes back, one sequence for every
robot, into one task per box: the steps from leaving home to coming back.
Each keeps its steps, and the ordering constraint the plan implies: a box
that was still on the truck when the plan was made can only be picked up
once it has arrived (the plan put it there with the truck's ``!!arrive``,
after the box before it was taken).  That is the task's ``after`` signal.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ..cpl.fleet_layout import FleetLayout
from ..errors import FleetError
from ..lpl.bindings import Bindings, bundled_bindings
from ..lpl.terms import Atom, Step, format_atom

__all__ = ["JointTask", "joint_problem", "split_plan", "arrival_signal", "DELIVER_ALL"]

DELIVER_ALL: Atom = ("DELIVER-ALL",)


def arrival_signal(box: str) -> str:
    """The name of the signal that says ``box`` is on the ramp: ``arrived-box7``."""
    return f"arrived-{box.lower()}"


@dataclass(frozen=True)
class JointTask:
    """One robot's part of the joint plan for one box."""

    index: int                      # its place in the plan (0 first)
    robot: str                      # lower case, as the fleet names robots
    box: str
    source: str
    target: str
    steps: tuple[Step, ...]
    after: str | None               # a signal to wait for before starting, or None

    @property
    def task(self) -> Atom:
        """The task this part carries out: ``(DELIVER ROBOT BOX TARGET HOME)``."""
        home = self.steps[-1][-1]
        return ("DELIVER", self.robot.upper(), self.box.upper(), self.target.upper(), home.upper())


def joint_problem(
    layout: FleetLayout,
    manifest: Sequence[tuple[str, str]],
    free_shelves: Sequence[str] | None = None,
) -> tuple[list[Atom], list[Atom]]:
    """The state and tasks of ``(deliver-all)`` for the whole truck ``manifest`` ((box, ramp node) in order)."""
    free = list(layout.shelves if free_shelves is None else free_shelves)
    if len(manifest) > len(free):
        raise FleetError(f"expected room for {len(manifest)} boxes on the shelves, found {len(free)} free places")
    state: list[Atom] = []
    for rank, robot in enumerate(layout.robots, start=1):
        home = layout.homes[robot]
        state += [("AT", robot, home), ("HOME", robot, home), ("BUSY", robot, "0"), ("RANK", robot, str(rank)),
                  ("HOLDING", robot, "NOTHING")]
    state += [("RAMP", node) for node in layout.ramp]
    for rank, shelf in enumerate(free, start=1):
        state += [("SHELF", shelf), ("FREE", shelf), ("RANK", shelf, str(rank))]
    last_at: dict[str, str] = {}
    for order, (box, node) in enumerate(manifest, start=1):
        if node in last_at:
            state.append(("BEHIND", box, last_at[node]))
        else:
            state.append(("BLOCKLOC", box, node))
        state.append(("ARRIVAL", box, str(order)))
        last_at[node] = box
    for robot in layout.robots:
        home = layout.homes[robot]
        for node in layout.ramp:
            state.append(("DIST", home, node, str(layout.distance_dm(home, node, robot))))
        for shelf in free:
            state.append(("DIST", shelf, home, str(layout.distance_dm(shelf, home, robot))))
    for node in layout.ramp:
        for shelf in free:
            state.append(("DIST", node, shelf, str(layout.distance_dm(node, shelf))))
    return [tuple(part.upper() for part in fact) for fact in state], [DELIVER_ALL]


def split_plan(
    steps: Sequence[Step],
    layout: FleetLayout,
    queued: Mapping[str, bool],
    bindings: Bindings | None = None,
) -> dict[str, list[JointTask]]:
    """Each robot's tasks in plan order; ``queued[box]`` is True for a box still on the truck at planning time."""
    binds = bindings or bundled_bindings("fleet")
    homes = {robot.upper(): home.upper() for robot, home in layout.homes.items()}
    open_parts: dict[str, list[Step]] = {}
    out: dict[str, list[JointTask]] = {robot: [] for robot in layout.robots}
    index = 0
    for step in steps:
        binding = binds.of(step)
        robot = binding.need(step, "robot") if binding.kind != "noop" else None
        if robot is None:
            continue
        if robot not in homes:
            raise FleetError(f"the joint plan has a step for {robot.lower()}, which is not in the fleet: "
                             f"{format_atom(step)}")
        part = open_parts.setdefault(robot, [])
        part.append(tuple(step))
        if binding.kind == "route" and binding.need(step, "to") == homes[robot]:
            out[robot.lower()].append(_task(index, robot, part, binds, queued))
            index += 1
            del open_parts[robot]
    if open_parts:
        robot, part = next(iter(open_parts.items()))
        raise FleetError(f"expected each part of the joint plan to end at its robot's home, found "
                         f"{robot.lower()}'s ending with {format_atom(part[-1])}")
    return out


def _task(index: int, robot: str, part: list[Step], binds: Bindings, queued: Mapping[str, bool]) -> JointTask:
    pickups = [s for s in part if binds.kind_of(s) == "pickup"]
    putdowns = [s for s in part if binds.kind_of(s) == "putdown"]
    if len(pickups) != 1 or len(putdowns) != 1:
        raise FleetError(f"expected one pickup and one putdown in each part of the joint plan, found "
                         f"{' '.join(format_atom(s) for s in part)}")
    box = binds.of(pickups[0]).need(pickups[0], "block").lower()
    source = ""
    for step in part:
        if step is pickups[0]:
            break
        if binds.kind_of(step) == "route":
            source = binds.of(step).need(step, "to").lower()
    target = (binds.of(putdowns[0]).arg(putdowns[0], "place") or "").lower()
    after = arrival_signal(box) if queued.get(box, False) else None
    return JointTask(index, robot.lower(), box, source, target, tuple(part), after)
