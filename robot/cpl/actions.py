"""Action requests: a peer drives the robot one Pattern of Behaviour at a time.

The paper: "Each message refers to a type of action, such as go forward,
pick up, turn ... Some actions may include parameters, such as direction".
The vocabulary, each answered ``ACK-LEDGE`` and then ``INFORM`` with the
outcome (or ``INFORM FAILURE`` with the reason):

=============================================  =====================================
``REQUEST :action FOLLOW-LINE``                FOLLOW_LINE to the next node ahead
``REQUEST :action TURN :params (:direction right)``  TURN_RIGHT (or ``left``: TURN_LEFT)
``REQUEST :action PICKUP [:params (:block B)]``      PICKUP from the place at this node
``REQUEST :action PUTDOWN``                    PUTDOWN on the place at this node
``REQUEST :action GOTO :params (:node N)``     the LPL's own route to N (turns, follows)
=============================================  =====================================

(``REQUEST :action STOP`` is not work but a command: :mod:`robot.cpl.control`.)

An action is checked twice, and refused each time before anything moves.
:func:`read_action`, when the message arrives: the name, every parameter
and its value, the node against the map (``:direction sideways``, an
unknown node or an unknown parameter is a :class:`BadActionError`).
:func:`prepare`, when its turn comes: against where the robot then
believes it stands and what its gripper senses (no track ahead, no cargo
place here, facing away from it, hands full ...: an
:class:`ActionNotPossibleError`).  What it prepares is an ordinary
:class:`~robot.lpl.translate.StepPobs`, run by the job runner like a plan
step, so the BBL's reactive checks (line lost, no box in reach, blocked)
and the domain's recovery apply unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

from clamr import Message, Symbol

from ..errors import ActionNotPossibleError, BadActionError, NoRouteError
from ..lpl.heading import turn_left, turn_right, turns_between
from ..lpl.pobs import FOLLOW_LINE, PICKUP, PUTDOWN, TURN_LEFT, TURN_RIGHT, PobName, PobOrder
from ..lpl.pose import NodePose
from ..lpl.routing import MapIndex
from ..lpl.terms import Step
from ..lpl.translate import StepPobs, Translator
from ..lpl.world_model import NOTHING, WorldModel
from .tasks import describe_value

__all__ = ["Action", "ACTIONS", "Prepared", "check_params", "is_action", "read_action", "prepare"]

#: Each action and the parameters it takes (all others are refused).
ACTIONS: dict[str, tuple[str, ...]] = {
    "FOLLOW-LINE": (),
    "TURN": ("direction",),
    "PICKUP": ("block",),
    "PUTDOWN": (),
    "GOTO": ("node",),
}
_REQUIRED = {"TURN": "direction", "GOTO": "node"}
_ALIASES = {"FOLLOW_LINE": "FOLLOW-LINE", "PICK-UP": "PICKUP", "PUT-DOWN": "PUTDOWN"}
_TURNS: dict[str, PobName] = {"RIGHT": TURN_RIGHT, "LEFT": TURN_LEFT}


@dataclass(frozen=True)
class Action:
    """A checked action request: its canonical name and parameters (map spellings, upper-case box)."""

    name: str
    direction: str | None = None  # RIGHT or LEFT
    node: str | None = None
    block: str | None = None

    def __str__(self) -> str:
        arg = self.direction or self.node or self.block
        return self.name if arg is None else f"{self.name} {arg.lower()}"


@dataclass(frozen=True)
class Prepared:
    """An action ready to run: its POBs, and the plan step whose effects to believe after them.

    ``step`` is None for a turn, which changes only the heading (``pobs.pose_after``).
    """

    pobs: StepPobs
    step: Step | None


def canonical(name: str) -> str | None:
    """The vocabulary's spelling of an action name, or None when it is not an action."""
    key = name.upper()
    key = _ALIASES.get(key, key)
    return key if key in ACTIONS else None


def is_action(name: str | None) -> bool:
    return name is not None and canonical(name) is not None


def _symbol_param(message: Message, name: str, key: str, expected: str) -> str:
    value = message.param(key)
    assert value is not None
    if not isinstance(value, Symbol):
        raise BadActionError(f"{name} :{key}: expected {expected}, found {describe_value(value)}")
    return value.upper


def check_params(message: Message, name: str, allowed: tuple[str, ...]) -> None:
    """Refuse a parameter ``name`` does not take (a typo would otherwise be silently ignored)."""
    for key in message.params:
        if key not in allowed:
            takes = ", ".join(f":{k}" for k in allowed) if allowed else "no parameters"
            raise BadActionError(f"{name} takes {takes}, found :{key}")


def read_action(message: Message, world: WorldModel) -> Action:
    """The action ``message`` asks for, checked against the vocabulary and the map."""
    assert message.action is not None
    name = canonical(message.action.name)
    if name is None:
        raise BadActionError(f"expected an action ({', '.join(a.lower() for a in ACTIONS)}), "
                             f"found {message.action.name}")
    check_params(message, name, ACTIONS[name])
    required = _REQUIRED.get(name)
    if required is not None and message.param(required) is None:
        raise BadActionError(f"{name}: expected :{required} {_describe_param(name, world)}, found none")
    if name == "TURN":
        direction = _symbol_param(message, name, "direction", "right or left")
        if direction not in _TURNS:
            raise BadActionError(f"TURN :direction: expected right or left, found {direction.lower()}")
        return Action(name, direction=direction)
    if name == "GOTO":
        node = _symbol_param(message, name, "node", "a node symbol")
        index = MapIndex(world.map)
        if not index.has_node(node):
            raise BadActionError(f"GOTO :node: expected a node of map {world.map.name!r} "
                                 f"({_node_range(world)}), found {node.lower()}")
        return Action(name, node=index.node_id(node))
    if name == "PICKUP" and message.param("block") is not None:
        block = _symbol_param(message, name, "block", "a box symbol")
        boxes = set(world.cargo) | {b.id.upper() for b in world.map.cargo}
        if block not in boxes:
            raise BadActionError(f"PICKUP :block: expected a box of map {world.map.name!r} "
                                 f"({', '.join(sorted(b.lower() for b in boxes)) or 'none'}), found {block.lower()}")
        return Action(name, block=block)
    return Action(name)


def _describe_param(name: str, world: WorldModel) -> str:
    return "right or left" if name == "TURN" else f"naming a node ({_node_range(world)})"


def _node_range(world: WorldModel) -> str:
    nodes = list(world.map.nodes)
    return f"{nodes[0]} ... {nodes[-1]}" if len(nodes) > 2 else ", ".join(nodes)


def _lines_at(world: WorldModel, node: str) -> dict[str, str]:
    """Headings a line leaves ``node`` in, and what each is (a track to a node, or a cargo place)."""
    lines: dict[str, str] = {
        world.map.heading_between(node, nxt): f"the track to {nxt}" for nxt in world.map.neighbours(node)
    }
    place = world.map.place_at(node)
    if place is not None:
        lines.setdefault(place.side, f"the cargo place ({place.obstacle})")
    return lines


def _where(pose: NodePose) -> str:
    return f"at {pose.node} facing {pose.heading}"


def prepare(action: Action, world: WorldModel, translator: Translator, gripper_holding: bool) -> Prepared:
    """The POBs for ``action`` from where the robot believes it is; refuse what cannot start here."""
    pose = world.pose
    robot = world.robot
    if action.name == "FOLLOW-LINE":
        ahead = [n for n in world.map.neighbours(pose.node) if world.map.heading_between(pose.node, n) == pose.heading]
        if not ahead:
            raise ActionNotPossibleError(f"FOLLOW-LINE {_where(pose)}: expected a track ahead, found none; "
                                         f"lines here lead {_headings(world, pose.node)}")
        nxt = ahead[0]
        order = PobOrder(FOLLOW_LINE, pose.node, nxt, pose.heading, 0)
        return Prepared(StepPobs(("FOLLOW-LINE",), 0, (order,), NodePose(nxt, pose.heading)),
                        ("!MOVE", robot, pose.node.upper(), nxt.upper()))
    if action.name == "TURN":
        assert action.direction is not None
        pob = _TURNS[action.direction]
        heading = turn_right(pose.heading) if pob == TURN_RIGHT else turn_left(pose.heading)
        if heading not in _lines_at(world, pose.node):
            raise ActionNotPossibleError(
                f"TURN {action.direction.lower()} {_where(pose)}: expected a line to the {heading} for the turn to "
                f"find, found none; lines here lead {_headings(world, pose.node)}")
        order = PobOrder(pob, pose.node, pose.node, heading, 0)
        return Prepared(StepPobs(("TURN", action.direction), 0, (order,), NodePose(pose.node, heading)), None)
    if action.name == "GOTO":
        assert action.node is not None
        step = ("!MOVE", robot, pose.node.upper(), action.node.upper())
        try:
            return Prepared(translator.translate_step(step, pose), step)
        except NoRouteError as exc:
            raise ActionNotPossibleError(f"GOTO {action.node}: {exc}") from exc
    return _prepare_cargo(action, world, gripper_holding)


def _headings(world: WorldModel, node: str) -> str:
    lines = _lines_at(world, node)
    return ", ".join(f"{heading} ({what})" for heading, what in sorted(lines.items())) or "nowhere"


def _prepare_cargo(action: Action, world: WorldModel, gripper_holding: bool) -> Prepared:
    pose, robot = world.pose, world.robot
    place = world.map.place_at(pose.node)
    if place is None:
        raise ActionNotPossibleError(f"{action.name} {_where(pose)}: expected a node with a cargo place, found "
                                     f"none at {pose.node}")
    if pose.heading != place.side:
        turns = " then ".join(t.lower().replace("_", " ") for t in turns_between(pose.heading, place.side))
        raise ActionNotPossibleError(f"{action.name} {_where(pose)}: expected to face the cargo place, which is to "
                                     f"the {place.side}; {turns} first")
    here = [block for block, node in world.cargo.items() if node == pose.node]
    if action.name == "PICKUP":
        if world.holding != NOTHING or gripper_holding:
            held = world.holding.lower() if world.holding != NOTHING else "a box"
            raise ActionNotPossibleError(f"PICKUP {_where(pose)}: expected an empty gripper, found it holding {held}")
        if action.block is not None and here and action.block not in here:
            raise ActionNotPossibleError(f"PICKUP {action.block.lower()} {_where(pose)}: the robot believes "
                                         f"{here[0].lower()} is on this place, not {action.block.lower()}")
        block = action.block or (here[0] if here else None)
        if block is None:
            raise ActionNotPossibleError(f"PICKUP {_where(pose)}: expected a box on this place, found it believed "
                                         "free; name the box with :block if it is there")
        # A failed PICKUP forgets the box's place only when it was believed here.
        order = PobOrder(PICKUP, pose.node, pose.node, pose.heading, 0, block=block.lower() if block in here else None)
        return Prepared(StepPobs(("PICKUP", block), 0, (order,), pose), ("!PICKUP", robot, block))
    if world.holding == NOTHING or not gripper_holding:
        found = "the gripper empty" if not gripper_holding else "no box believed held"
        raise ActionNotPossibleError(f"PUTDOWN {_where(pose)}: expected to hold a box, found {found}")
    if here:
        raise ActionNotPossibleError(f"PUTDOWN {_where(pose)}: expected a free place, found {here[0].lower()} on it")
    order = PobOrder(PUTDOWN, pose.node, pose.node, pose.heading, 0, block=world.holding.lower())
    return Prepared(StepPobs(("PUTDOWN", world.holding), 0, (order,), pose),
                    ("!PUTDOWN", robot, world.holding, pose.node.upper()))
