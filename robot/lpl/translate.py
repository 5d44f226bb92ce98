"""Plan steps to POBs (paper, Sec. 5 and Fig. 9).

"Translating plan tasks into POBs does not always involve a one to one
translation": a route (the forklift's ``!move``) becomes a FOLLOW_LINE per
track, with turns wherever the heading changes; a pickup or putdown
(``!pickup``, ``!putdown``) becomes a turn to face the cargo place's side,
then PICKUP or PUTDOWN; a no-op becomes nothing.  Which operator is which,
and which argument names the robot, the nodes and the box, is the domain's
binding file (:mod:`robot.lpl.bindings`), not code.  The translator tracks
the pose as it goes so each step starts where the previous one left the
robot.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from warehouse_maps import WarehouseMap

from ..errors import TranslationError, WorldMismatchError
from .bindings import Bindings, OperatorBinding, bundled_bindings
from .heading import turn_left, turn_right, turns_between
from .pobs import FOLLOW_LINE, PICKUP, PUTDOWN, TURN_RIGHT, PobName, PobOrder
from .pose import NodePose
from .routing import MapIndex, Route, route
from .terms import Step, format_atom

__all__ = ["StepPobs", "Translator"]


@dataclass(frozen=True)
class StepPobs:
    """The POBs one plan step became, and the pose after them."""

    step: Step
    index: int
    pobs: tuple[PobOrder, ...]
    pose_after: NodePose


class Translator:
    """Turns plan steps into POB orders on one map, for one robot, by a domain's bindings.

    ``bindings`` default to the forklift domain's.
    """

    def __init__(self, warehouse: WarehouseMap, robot_id: str, bindings: Bindings | None = None) -> None:
        self.map = warehouse
        self.bindings = bindings if bindings is not None else bundled_bindings("forklift")
        self.index = MapIndex(warehouse)
        self.robot = robot_id.upper()
        #: Tracks found blocked; routes avoid them until cleared.
        self.blocked: set[frozenset[str]] = set()
        # The paper's LPL "has plans for moving from one node to another":
        # each route is worked out once, then remembered.
        self._routes: dict[tuple[str, str, str, frozenset[frozenset[str]]], Route] = {}

    def translate_plan(
        self,
        steps: Sequence[Step],
        pose: NodePose,
        cargo: Mapping[str, str] | None = None,
        first_index: int = 0,
    ) -> list[StepPobs]:
        """Translate a whole plan from ``pose``; ``cargo`` maps BLOCK -> map node.

        ``cargo`` lets the translator check a ``!pickup`` against where the
        robot believes the box is; without it the check is skipped.
        """
        known = {k.upper(): v for k, v in (cargo or {}).items()}
        out: list[StepPobs] = []
        for offset, step in enumerate(steps):
            translated = self.translate_step(step, pose, first_index + offset, known)
            out.append(translated)
            pose = translated.pose_after
            binding = self.bindings.of(step)
            block = binding.arg(step, "block")
            if binding.kind == "pickup" and block is not None:
                known.pop(block, None)
            elif binding.kind == "putdown" and block is not None:
                known[block] = pose.node
        return out

    def translate_step(
        self, step: Step, pose: NodePose, index: int = 0, cargo: Mapping[str, str] | None = None
    ) -> StepPobs:
        """Translate one step; raises TranslationError when it cannot start from ``pose``."""
        binding = self.bindings.of(step)
        robot = binding.arg(step, "robot")
        if robot is not None and robot != self.robot:
            raise TranslationError(f"step {format_atom(step)} is for {robot}, expected {self.robot}")
        if binding.kind == "route":
            return self._move(step, binding, pose, index)
        if binding.kind == "noop":
            return StepPobs(step, index, (), pose)
        return self._handle(step, binding, pose, index, cargo or {})

    def _move(self, step: Step, binding: OperatorBinding, pose: NodePose, index: int) -> StepPobs:
        start, goal = self.index.node_id(binding.need(step, "from")), self.index.node_id(binding.need(step, "to"))
        if start != pose.node:
            raise WorldMismatchError(
                f"step {format_atom(step)} starts at {start}, but the robot is at {pose.node}"
            )
        key = (start, goal, pose.heading, frozenset(self.blocked))
        path = self._routes.get(key)
        if path is None:
            if len(self._routes) >= 4096:
                self._routes.clear()
            path = self._routes[key] = route(self.map, start, goal, pose.heading, key[3])
        pobs: list[PobOrder] = []
        heading = pose.heading
        for here, nxt in path.hops:
            towards = self.map.heading_between(here, nxt)
            pobs += self._turns(heading, towards, here, index)
            heading = towards
            pobs.append(PobOrder(FOLLOW_LINE, here, nxt, heading, index))
        return StepPobs(step, index, tuple(pobs), NodePose(goal, heading))

    def _handle(
        self, step: Step, binding: OperatorBinding, pose: NodePose, index: int, cargo: Mapping[str, str]
    ) -> StepPobs:
        block = binding.need(step, "block")
        place = binding.arg(step, "place")
        node = pose.node
        if place is not None and self.index.node_id(place) != node:
            doing = "puts down" if binding.kind == "putdown" else "picks up"
            raise WorldMismatchError(
                f"step {format_atom(step)} {doing} at {self.index.node_id(place)}, but the robot is at {node}"
            )
        if binding.kind == "pickup" and block in cargo and cargo[block] != node:
            raise WorldMismatchError(
                f"step {format_atom(step)}: {block} is at {cargo[block]}, but the robot is at {node}"
            )
        cargo_place = self.map.place_at(node)
        if cargo_place is None:
            raise TranslationError(f"step {format_atom(step)}: node {node} is not a cargo place")
        pobs = self._turns(pose.heading, cargo_place.side, node, index)
        name: PobName = PICKUP if binding.kind == "pickup" else PUTDOWN
        pobs.append(PobOrder(name, node, node, cargo_place.side, index, block=block.lower()))
        return StepPobs(step, index, tuple(pobs), NodePose(node, cargo_place.side))

    @staticmethod
    def _turns(current: str, wanted: str, node: str, index: int) -> list[PobOrder]:
        out: list[PobOrder] = []
        heading = current
        for turn in turns_between(current, wanted):
            heading = turn_right(heading) if turn == TURN_RIGHT else turn_left(heading)
            out.append(PobOrder(turn, node, node, heading, index))
        return out
