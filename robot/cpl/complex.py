"""Complex messages (``SEQUENCE``, ``CONDITIONAL``) read into work the robot can run.

"CLAMR also provides a means of representing complex messages, including
sequences of actions and conditional actions" (the paper).  The codec reads
both forms; this module decides what the robot accepts inside them and
checks all of it before anything is acknowledged, so a bad member anywhere
refuses the whole message and nothing moves:

* a member is an action request (:mod:`robot.cpl.actions`), a
  ``REQUEST :action TASK`` (its tasks checked as a lone request's are), or
  another ``SEQUENCE`` or ``CONDITIONAL``; anything else (a ``QUERY``, a
  ``STOP``, an ``OFFER`` ...) is refused, saying so;
* ``:if`` is read as a condition over the beliefs (:mod:`robot.cpl.beliefs`);
* :class:`ComplexLimits` caps the nesting depth, the members of one
  sequence and the messages of the whole tree, so one message cannot
  occupy the robot (or the size of its answer) without bound.

What a node of the tree does when it runs is :mod:`robot.cpl.execute`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias, TypeVar

from clamr import AnyMessage, Conditional, Message, Performative, Sequence

from ..errors import BadActionError, ComplexLimitError, CplError, LplError
from ..lpl.terms import Atom
from ..lpl.world_model import WorldModel
from .actions import Action, is_action, read_action
from .beliefs import Condition, read_condition

__all__ = [
    "ActionNode",
    "TaskNode",
    "SequenceNode",
    "ConditionalNode",
    "Node",
    "ComplexLimits",
    "read_work",
    "kind_of",
]


@dataclass(frozen=True)
class ComplexLimits:
    """How big a complex message the robot takes on."""

    max_depth: int = 8  # SEQUENCE/CONDITIONAL nested in each other
    max_members: int = 64  # messages in one SEQUENCE
    max_messages: int = 256  # messages in the whole tree, complex ones included


@dataclass(frozen=True)
class ActionNode:
    message: Message
    action: Action


@dataclass(frozen=True)
class TaskNode:
    message: Message
    tasks: tuple[Atom, ...]


@dataclass(frozen=True)
class SequenceNode:
    message: Sequence
    members: tuple[Node, ...]


@dataclass(frozen=True)
class ConditionalNode:
    message: Conditional
    condition: Condition
    then: Node
    otherwise: Node | None


Node: TypeAlias = ActionNode | TaskNode | SequenceNode | ConditionalNode

#: Reads a ``REQUEST :action TASK``'s tasks (the CPL's own check); raises an LplError.
TaskReader = Callable[[Message], tuple[Atom, ...]]

_T = TypeVar("_T")
_MEMBERS = (
    "an action request (follow-line, turn, pickup, putdown, goto), a REQUEST :action TASK, a SEQUENCE or a CONDITIONAL"
)


def kind_of(node: Node) -> str:
    """What a node is, as its outcome names it: the action, TASK, SEQUENCE or CONDITIONAL."""
    if isinstance(node, ActionNode):
        return node.action.name
    if isinstance(node, TaskNode):
        return "TASK"
    return "SEQUENCE" if isinstance(node, SequenceNode) else "CONDITIONAL"


def read_work(message: AnyMessage, world: WorldModel, read_tasks: TaskReader,
              limits: ComplexLimits = ComplexLimits()) -> Node:
    """The work ``message`` asks for, checked through and through; raise a CplError or LplError otherwise."""
    return _Reader(world, read_tasks, limits).node(message, 1)


class _Reader:
    def __init__(self, world: WorldModel, read_tasks: TaskReader, limits: ComplexLimits) -> None:
        self.world = world
        self.read_tasks = read_tasks
        self.limits = limits
        self.messages = 0

    def node(self, message: AnyMessage, depth: int) -> Node:
        self.messages += 1
        if self.messages > self.limits.max_messages:
            raise ComplexLimitError(f"expected a complex message of at most {self.limits.max_messages} messages "
                                    "in all, found more")
        if isinstance(message, Sequence):
            self._deeper(depth)
            if len(message.messages) > self.limits.max_members:
                raise ComplexLimitError(f"expected a SEQUENCE of at most {self.limits.max_members} messages, "
                                        f"found {len(message.messages)}")
            members = tuple(self._member(m, depth, f"member {i}") for i, m in enumerate(message.messages, 1))
            return SequenceNode(message, members)
        if isinstance(message, Conditional):
            self._deeper(depth)
            condition = self._within(":if", lambda: read_condition(message.condition, self.world))
            then = self._member(message.then, depth, ":then")
            otherwise = None if message.otherwise is None else self._member(message.otherwise, depth, ":else")
            return ConditionalNode(message, condition, then, otherwise)
        return self._simple(message)

    def _deeper(self, depth: int) -> None:
        if depth > self.limits.max_depth:
            raise ComplexLimitError(f"expected complex messages nested at most {self.limits.max_depth} deep, "
                                    f"found {depth} deep")

    def _member(self, message: AnyMessage, depth: int, where: str) -> Node:
        return self._within(where, lambda: self.node(message, depth + 1))

    def _within(self, where: str, read: Callable[[], _T]) -> _T:
        try:
            return read()
        except ComplexLimitError:
            raise  # a cap is the whole message's, not one member's
        except CplError as exc:
            raise type(exc)(f"{where}: {exc}") from exc
        except LplError as exc:
            raise BadActionError(f"{where}: {exc}") from exc

    def _simple(self, message: Message) -> Node:
        action = message.action_name
        if message.performative is Performative.REQUEST and action == "TASK":
            return TaskNode(message, self.read_tasks(message))
        if message.performative is Performative.REQUEST and is_action(action):
            return ActionNode(message, read_action(message, self.world))
        found = f"{message.performative.value} :action {action.lower() if action else 'none'}"
        if message.performative is Performative.REQUEST and action in ("STOP", "CANCEL", "SHUTDOWN"):
            found += f" ({action.lower()} acts at once, so it is sent on its own)"
        raise BadActionError(f"expected {_MEMBERS}, found {found}")

