"""What the robot believes about the warehouse (the LPL's world model).

The beliefs are the facts of the forklift domain: where the robot is, what
it holds, where each box is, which cargo places are free.  They start from
the map, change as plan steps succeed, and are corrected by observations
when the world turns out to differ (then the LPL re-plans).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from warehouse_maps import WarehouseMap

from ..errors import WorldMismatchError
from .bindings import Bindings, bundled_bindings
from .pose import NodePose
from .routing import MapIndex
from .terms import Atom, Step, format_atom

__all__ = ["WorldModel", "NOTHING"]

NOTHING = "NOTHING"

#: Fact order in a REQUEST PLAN: the order of the paper's Fig. 7 problem.
_PREDICATE_ORDER = ("FREE", "BLOCKLOC", "HOLDING", "AT")


@dataclass
class WorldModel:
    """Mutable beliefs of one robot; all symbols upper-case, nodes in map spelling."""

    map: WarehouseMap
    robot: str
    pose: NodePose
    holding: str = NOTHING
    cargo: dict[str, str] = field(default_factory=dict)  # BLOCK -> map node id
    #: Which operators pick up and put down (the domain's binding file; forklift's by default).
    bindings: Bindings = field(default_factory=lambda: bundled_bindings("forklift"))

    @classmethod
    def from_map(cls, warehouse: WarehouseMap, robot_id: str) -> WorldModel:
        """Beliefs at the start: the robot's start pose and the map's cargo."""
        start = warehouse.robot(robot_id)
        cargo = {box.id.upper(): box.place for box in warehouse.cargo}
        return cls(warehouse, robot_id.upper(), NodePose(start.node, start.heading), NOTHING, cargo)

    # -- facts ------------------------------------------------------------

    def free_places(self) -> list[str]:
        """Cargo places (map spelling) with no box on them, in map order."""
        taken = set(self.cargo.values())
        return [node for node in self.map.places if node not in taken]

    def facts(self) -> list[Atom]:
        """Every belief as a domain fact, in a fixed order."""
        out: list[Atom] = [("FREE", node.upper()) for node in self.free_places()]
        out += [("BLOCKLOC", block, node.upper()) for block, node in sorted(self.cargo.items())]
        out.append(("HOLDING", self.robot, self.holding))
        out.append(("AT", self.robot, self.pose.node.upper()))
        return out

    def relevant_facts(self, tasks: Iterable[Atom]) -> list[Atom]:
        """The facts a planner needs for ``tasks``: those naming a task argument.

        For ``(unload robot1 block1 node11)`` that is exactly the paper's Fig. 7
        state: (free node11) (blockloc block1 node6) (holding robot1 nothing)
        (at robot1 node1).  Facts about the robot itself are always included.
        """
        names = {self.robot}
        for task in tasks:
            names.update(part.upper() for part in task[1:])
        picked = [f for f in self.facts() if names.intersection(f[1:])]
        return sorted(picked, key=lambda f: _PREDICATE_ORDER.index(f[0]) if f[0] in _PREDICATE_ORDER else 99)

    # -- updates ----------------------------------------------------------

    def apply_step(self, step: Step, pose_after: NodePose) -> None:
        """Believe the effects of a step that the BBL carried out (its kind from the bindings)."""
        binding = self.bindings.of(step)
        if binding.kind == "pickup":
            block = binding.need(step, "block")
            self.cargo.pop(block, None)
            self.holding = block
        elif binding.kind == "putdown":
            self.cargo[binding.need(step, "block")] = pose_after.node
            self.holding = NOTHING
        self.pose = pose_after

    def observe_pose(self, pose: NodePose) -> None:
        """Correct the belief about where the robot is (after a failed POB)."""
        self.pose = pose

    def observe_missing(self, block: str) -> None:
        """A box the plan assumed is not where we believed: forget its place."""
        self.cargo.pop(block.upper(), None)

    def observe_box(self, block: str, node: str) -> None:
        """A box was seen on the place at ``node``."""
        block = block.upper()
        for other, where in list(self.cargo.items()):
            if where == node and other != block:
                del self.cargo[other]
        self.cargo[block] = node

    def observe_holding(self, block: str | None) -> None:
        """What the gripper really holds (None or NOTHING for empty)."""
        self.holding = NOTHING if block in (None, NOTHING) else str(block).upper()

    def check_task(self, task: Atom) -> None:
        """Reject tasks naming nodes or boxes this map does not have."""
        index = MapIndex(self.map)
        boxes = set(self.cargo) | {box.id.upper() for box in self.map.cargo}
        if self.holding != NOTHING:
            boxes.add(self.holding)
        for arg in task[1:]:
            if arg == self.robot or index.has_node(arg) or arg in boxes:
                continue
            raise WorldMismatchError(
                f"task {format_atom(task)}: {arg} is not a robot, node or box on map {self.map.name!r}"
            )
