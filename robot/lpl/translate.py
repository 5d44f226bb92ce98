"""Plan steps to POBs (paper, Sec. 5 and Fig. 9).

"Translating plan tasks into POBs does not always involve a one to one
translation": a ``!move`` becomes a FOLLOW_LINE per track on its route,
with turns wherever the heading changes; ``!pickup`` and ``!putdown``
become a turn to face the cargo place's side, then PICKUP or PUTDOWN.
The translator tracks the pose as it goes so each step starts where the
previous one left the robot.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from warehouse_maps import WarehouseMap

from ..errors import TranslationError, WorldMismatchError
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
    """Turns plan steps into POB orders on one map, for one robot."""

    def __init__(self, warehouse: WarehouseMap, robot_id: str) -> None:
        self.map = warehouse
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
            head = step[0].upper()
            if head == "!PICKUP" and len(step) >= 3:
                known.pop(step[2].upper(), None)
            elif head == "!PUTDOWN" and len(step) >= 4:
                known[step[2].upper()] = self.index.node_id(step[3])
        return out

    def translate_step(
        self, step: Step, pose: NodePose, index: int = 0, cargo: Mapping[str, str] | None = None
    ) -> StepPobs:
        """Translate one step; raises TranslationError when it cannot start from ``pose``."""
        if not step:
            raise TranslationError("expected a plan step such as (!MOVE ROBOT1 NODE1 NODE6), found ()")
        head = step[0].upper()
        if len(step) > 1 and step[1].upper() != self.robot:
            raise TranslationError(f"step {format_atom(step)} is for {step[1]}, expected {self.robot}")
        if head == "!MOVE":
            return self._move(step, pose, index)
        if head in ("!PICKUP", "!PUTDOWN"):
            return self._handle(step, pose, index, cargo or {})
        raise TranslationError(
            f"expected a step of !move, !pickup or !putdown, found {format_atom(step)}"
        )

    def _move(self, step: Step, pose: NodePose, index: int) -> StepPobs:
        if len(step) != 4:
            raise TranslationError(f"expected (!MOVE robot from to), found {format_atom(step)}")
        start, goal = self.index.node_id(step[2]), self.index.node_id(step[3])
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

    def _handle(self, step: Step, pose: NodePose, index: int, cargo: Mapping[str, str]) -> StepPobs:
        head = step[0].upper()
        if head == "!PICKUP" and len(step) != 3:
            raise TranslationError(f"expected (!PICKUP robot block), found {format_atom(step)}")
        if head == "!PUTDOWN" and len(step) != 4:
            raise TranslationError(f"expected (!PUTDOWN robot block place), found {format_atom(step)}")
        block = step[2].upper()
        node = pose.node
        if head == "!PUTDOWN":
            wanted = self.index.node_id(step[3])
            if wanted != node:
                raise WorldMismatchError(
                    f"step {format_atom(step)} puts down at {wanted}, but the robot is at {node}"
                )
        elif block in cargo and cargo[block] != node:
            raise WorldMismatchError(
                f"step {format_atom(step)}: {block} is at {cargo[block]}, but the robot is at {node}"
            )
        place = self.map.place_at(node)
        if place is None:
            raise TranslationError(f"step {format_atom(step)}: node {node} is not a cargo place")
        pobs = self._turns(pose.heading, place.side, node, index)
        name: PobName = PICKUP if head == "!PICKUP" else PUTDOWN
        pobs.append(PobOrder(name, node, node, place.side, index, block=block.lower()))
        return StepPobs(step, index, tuple(pobs), NodePose(node, place.side))

    @staticmethod
    def _turns(current: str, wanted: str, node: str, index: int) -> list[PobOrder]:
        out: list[PobOrder] = []
        heading = current
        for turn in turns_between(current, wanted):
            heading = turn_right(heading) if turn == TURN_RIGHT else turn_left(heading)
            out.append(PobOrder(turn, node, node, heading, index))
        return out
