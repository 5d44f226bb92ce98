"""Reading a peer's action requests, conditions and complex messages, before anything moves.

These are the checks made when a message arrives (and, for ``prepare``, when
an action's turn comes): every refusal says what was expected and what was
found.  Running the work is tested over real sockets elsewhere.
"""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from clamr import Conditional, Message, Performative, Sequence, decode, from_plain, request
from robot.cpl.actions import Action, prepare, read_action
from robot.cpl.beliefs import BELIEF_ARITY, And, Beliefs, Literal, Not, read_condition
from robot.cpl.complex import ActionNode, ComplexLimits, ConditionalNode, SequenceNode, TaskNode, read_work
from robot.errors import ActionNotPossibleError, BadActionError, ComplexLimitError, CplError
from robot.lpl.pose import NodePose
from robot.lpl.translate import Translator
from robot.lpl.world_model import WorldModel


@pytest.fixture
def world() -> WorldModel:
    return WorldModel.from_map(wm.load_map("forklift"), "robot1")


def value(text: str) -> object:
    """A CLAMR value as the codec reads it off the wire."""
    got = decode(f"(QUERY :id q :action HOLDS :params (:literal {text}))".encode())
    assert isinstance(got, Message)
    return got.param("literal")


# -- beliefs --------------------------------------------------------------------


def test_the_belief_predicates_are_exactly_the_facts_of_a_plan_request(world: WorldModel) -> None:
    assert {(f[0], len(f) - 1) for f in world.facts()} == set(BELIEF_ARITY.items())
    assert Beliefs(world).facts() == world.facts()  # the very facts, in the REQUEST PLAN's order


def test_conditions_are_evaluated_against_the_beliefs_now(world: WorldModel) -> None:
    beliefs = Beliefs(world)

    def holds(text: str) -> bool:
        return beliefs.holds(beliefs.read(value(text)))  # type: ignore[arg-type]

    assert holds("(holding robot1 nothing)") and holds("(HOLDING Robot1 NOTHING)")
    assert holds("(blockloc block1 node6)") and not holds("(blockloc block1 node11)")
    assert holds("(and (at robot1 node1) (free node11) (not (free node6)))")
    assert not holds("(and (at robot1 node1) (holding robot1 block1))")
    world.observe_holding("block1")
    world.observe_missing("block1")
    assert holds("(holding robot1 block1)") and holds("(free node6)")


def test_a_condition_is_read_into_its_parts(world: WorldModel) -> None:
    got = read_condition(value("(and (not (free node6)) (at robot1 node1))"), world)  # type: ignore[arg-type]
    assert got == And((Not(Literal(("FREE", "NODE6"))), Literal(("AT", "ROBOT1", "NODE1"))))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("(holdin robot1 block1)", "expected a literal over the robot's beliefs (free, blockloc, holding, at) or "
                                   "and, not; found the symbol holdin as the head"),
        ("(holding robot1)", "expected holding with 2 arguments, found (holding robot1)"),
        ("(holding robot1 blok1)", "found blok1"),
        ("(at robot1 ?where)", "expected a ground literal, found the variable ?where"),
        ('(at robot1 "node1")', 'to be symbols, found the string "node1"'),
        ("(or (free node6) (free node11))", "found the symbol or as the head"),
        ("(not (free node6) (free node11))", "expected (not C) with one condition"),
        ("(and)", "expected (and C1 C2 ...) with at least one condition"),
        ("holding", "expected a condition, a literal such as (holding robot1 block1)"),
        ("()", "found the empty list ()"),
    ],
)
def test_bad_conditions_are_refused_saying_why(world: WorldModel, text: str, message: str) -> None:
    with pytest.raises(BadActionError, match=None) as caught:
        read_condition(value(text), world)  # type: ignore[arg-type]
    assert message in str(caught.value)


def test_conditions_have_depth_and_size_caps(world: WorldModel) -> None:
    deep = "(free node11)"
    for _ in range(9):
        deep = f"(not {deep})"
    with pytest.raises(ComplexLimitError, match="nested at most 8 deep"):
        read_condition(value(deep), world)  # type: ignore[arg-type]
    wide = "(and " + " ".join(["(free node11)"] * 33) + ")"
    with pytest.raises(ComplexLimitError, match="at most 32 literals"):
        read_condition(value(wide), world)  # type: ignore[arg-type]


# -- actions --------------------------------------------------------------------


def action(name: str, **params: object) -> Message:
    return request(name, params, id="a1", sender="peer")


@pytest.mark.parametrize(
    ("message", "expected"),
    [
        (action("FOLLOW-LINE"), Action("FOLLOW-LINE")),
        (action("follow_line"), Action("FOLLOW-LINE")),
        (action("TURN", direction="right"), Action("TURN", direction="RIGHT")),
        (action("turn", direction="LEFT"), Action("TURN", direction="LEFT")),
        (action("PICKUP"), Action("PICKUP")),
        (action("PICKUP", block="Block1"), Action("PICKUP", block="BLOCK1")),
        (action("PUTDOWN"), Action("PUTDOWN")),
        (action("GOTO", node="NODE11"), Action("GOTO", node="node11")),
    ],
)
def test_the_action_vocabulary(world: WorldModel, message: Message, expected: Action) -> None:
    assert read_action(message, world) == expected


@pytest.mark.parametrize(
    ("message", "reason"),
    [
        (action("TURN", direction="sideways"), "TURN :direction: expected right or left, found sideways"),
        (action("TURN"), "TURN: expected :direction right or left, found none"),
        (action("TURN", direction=3), "TURN :direction: expected right or left, found the number 3"),
        (action("GOTO", node="node99"), "GOTO :node: expected a node of map 'forklift' (node1 ... node14), "
                                        "found node99"),
        (action("GOTO"), "GOTO: expected :node naming a node"),
        (action("FOLLOW-LINE", speed=2), "FOLLOW-LINE takes no parameters, found :speed"),
        (action("TURN", direction="right", angle=90), "TURN takes :direction, found :angle"),
        (action("PICKUP", block="block7"), "PICKUP :block: expected a box of map 'forklift' (block1), found block7"),
    ],
)
def test_bad_parameters_are_refused_saying_what_was_expected(world: WorldModel, message: Message,
                                                             reason: str) -> None:
    with pytest.raises(BadActionError) as caught:
        read_action(message, world)
    assert str(caught.value) == reason or reason in str(caught.value)


def prepared_pobs(world: WorldModel, act: Action, holding: bool = False) -> list[str]:
    got = prepare(act, world, Translator(world.map, "robot1"), holding)
    return [p.name for p in got.pobs.pobs]


def test_goto_is_the_lpls_own_route(world: WorldModel) -> None:
    # From node1 facing north to node6: Fig. 9's first seven POBs.
    assert prepared_pobs(world, Action("GOTO", node="node6")) == [
        "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE"]
    got = prepare(Action("GOTO", node="node6"), world, Translator(world.map, "robot1"), False)
    assert got.step == ("!MOVE", "ROBOT1", "NODE1", "NODE6") and got.pobs.pose_after == NodePose("node6", "south")
    assert prepared_pobs(world, Action("GOTO", node="node1")) == []


@pytest.mark.parametrize(
    ("pose", "act", "holding", "reason"),
    [
        (NodePose("node3", "north"), Action("FOLLOW-LINE"), False, "FOLLOW-LINE at node3 facing north: expected a "
                                                                   "track ahead, found none"),
        (NodePose("node1", "north"), Action("TURN", direction="LEFT"), False, "expected a line to the west"),
        (NodePose("node4", "east"), Action("PICKUP"), False, "expected a node with a cargo place, found none at "
                                                            "node4"),
        (NodePose("node6", "south"), Action("PICKUP"), False, "expected to face the cargo place, which is to the "
                                                             "west; turn right first"),
        (NodePose("node6", "west"), Action("PICKUP"), True, "expected an empty gripper, found it holding a box"),
        (NodePose("node1", "east"), Action("PICKUP"), False, "found it believed free; name the box with :block"),
        (NodePose("node1", "east"), Action("PUTDOWN"), False, "expected to hold a box, found the gripper empty"),
    ],
)
def test_actions_that_cannot_start_from_here_are_refused(world: WorldModel, pose: NodePose, act: Action,
                                                         holding: bool, reason: str) -> None:
    world.observe_pose(pose)
    with pytest.raises(ActionNotPossibleError) as caught:
        prepare(act, world, Translator(world.map, "robot1"), holding)
    assert reason in str(caught.value)


def test_pickup_and_putdown_name_the_box_and_its_place(world: WorldModel) -> None:
    world.observe_pose(NodePose("node6", "west"))
    got = prepare(Action("PICKUP"), world, Translator(world.map, "robot1"), False)
    assert got.step == ("!PICKUP", "ROBOT1", "BLOCK1") and got.pobs.pobs[0].block == "block1"
    world.apply_step(got.step, got.pobs.pose_after)
    assert prepared_pobs(world, Action("PUTDOWN"), holding=True) == ["PUTDOWN"]
    world.observe_pose(NodePose("node1", "east"))
    # Named at a place where it is not believed: it is tried, but a failure will not forget it was at node6.
    world.observe_holding(None)
    world.observe_box("block1", "node6")
    named = prepare(Action("PICKUP", block="BLOCK1"), world, Translator(world.map, "robot1"), False)
    assert named.pobs.pobs[0].block is None and named.step == ("!PICKUP", "ROBOT1", "BLOCK1")


# -- complex messages -----------------------------------------------------------


def tasks_of(message: Message) -> tuple[tuple[str, ...], ...]:
    task = message.param("task")
    assert isinstance(task, tuple)
    return (tuple(str(part).upper() for part in task),)


def test_a_sequence_and_a_conditional_are_read_whole(world: WorldModel) -> None:
    inner = Sequence((action("TURN", direction="right"), action("PICKUP")))
    cond = Conditional(from_plain(("holding", "robot1", "nothing")), inner, action("GOTO", node="node11"))
    task = request("TASK", {"task": ("unload", "robot1", "block1", "node11")})
    node = read_work(Sequence((action("GOTO", node="node6"), cond, task), id="s1"), world, tasks_of)
    assert isinstance(node, SequenceNode) and len(node.members) == 3
    goto, conditional, job = node.members
    assert isinstance(goto, ActionNode) and goto.action == Action("GOTO", node="node6")
    assert isinstance(conditional, ConditionalNode) and isinstance(conditional.then, SequenceNode)
    assert conditional.condition == Literal(("HOLDING", "ROBOT1", "NOTHING"))
    assert isinstance(job, TaskNode) and job.tasks == (("UNLOAD", "ROBOT1", "BLOCK1", "NODE11"),)


@pytest.mark.parametrize(
    ("member", "reason"),
    [
        (Message(Performative.QUERY, action="STATUS"), "member 2: expected an action request (follow-line, turn, "
                                                       "pickup, putdown, goto), a REQUEST :action TASK, a SEQUENCE "
                                                       "or a CONDITIONAL, found QUERY :action status"),
        (request("STOP"), "found REQUEST :action stop (stop acts at once, so it is sent on its own)"),
        (request("DANCE"), "found REQUEST :action dance"),
        (action("TURN", direction="sideways"), "member 2: TURN :direction: expected right or left, found sideways"),
        (Sequence((action("GOTO", node="node99"),)), "member 2: member 1: GOTO :node"),
        (Conditional(from_plain(("holdin", "robot1", "x")), action("PICKUP")), "member 2: :if: expected a literal"),
    ],
)
def test_one_bad_member_anywhere_refuses_the_whole_message(world: WorldModel, member: object, reason: str) -> None:
    message = Sequence((action("FOLLOW-LINE"), member), id="s1")  # type: ignore[arg-type]
    with pytest.raises(CplError) as caught:
        read_work(message, world, tasks_of)
    assert reason in str(caught.value)


def test_complex_messages_have_depth_and_length_caps(world: WorldModel) -> None:
    limits = ComplexLimits(max_depth=3, max_members=4, max_messages=10)
    deep: object = action("FOLLOW-LINE")
    for _ in range(4):
        deep = Sequence((deep,))  # type: ignore[arg-type]
    with pytest.raises(ComplexLimitError, match="expected complex messages nested at most 3 deep, found 4 deep"):
        read_work(deep, world, tasks_of, limits)  # type: ignore[arg-type]
    long = Sequence(tuple(action("FOLLOW-LINE") for _ in range(5)))
    with pytest.raises(ComplexLimitError, match="expected a SEQUENCE of at most 4 messages, found 5"):
        read_work(long, world, tasks_of, limits)
    wide = Sequence(tuple(Sequence(tuple(action("FOLLOW-LINE") for _ in range(3))) for _ in range(3)))
    with pytest.raises(ComplexLimitError, match="expected a complex message of at most 10 messages in all"):
        read_work(wide, world, tasks_of, limits)
    # The defaults: 8 deep, 64 members, 256 messages.
    assert ComplexLimits() == ComplexLimits(max_depth=8, max_members=64, max_messages=256)
