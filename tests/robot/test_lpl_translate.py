"""Plan steps to POBs: the paper's plan gives exactly Fig. 9 (7, 2, 8, 2)."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from robot.errors import TranslationError, WorldMismatchError
from robot.lpl.pose import NodePose
from robot.lpl.translate import Translator

# Fig. 8 (a fact about SHOP2's output) and Fig. 9 (the paper's POBs).
FIG8_PLAN = [
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
]
FIG9_POBS = (  # one line per plan step: 7, 2, 8 and 2 POBs
    ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE"]
    + ["TURN_RIGHT", "PICKUP"]
    + ["TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE"]
    + ["TURN_LEFT", "PUTDOWN"]
)

FORKLIFT = wm.load_map("forklift")


@pytest.fixture
def translator() -> Translator:
    return Translator(FORKLIFT, "robot1")


def test_fig9_exactly(translator: Translator) -> None:
    steps = translator.translate_plan(FIG8_PLAN, NodePose("node1", "north"), {"block1": "node6"})
    assert [len(s.pobs) for s in steps] == [7, 2, 8, 2]
    assert [p.name for s in steps for p in s.pobs] == FIG9_POBS


def test_pose_after_each_step(translator: Translator) -> None:
    steps = translator.translate_plan(FIG8_PLAN, NodePose("node1", "north"))
    assert [s.pose_after for s in steps] == [
        NodePose("node6", "south"), NodePose("node6", "west"), NodePose("node11", "west"), NodePose("node11", "south"),
    ]


def test_pob_orders_carry_expected_nodes(translator: Translator) -> None:
    steps = translator.translate_plan(FIG8_PLAN, NodePose("node1", "north"))
    follows = [(p.node, p.end_node) for p in steps[0].pobs if p.name == "FOLLOW_LINE"]
    assert follows == [
        ("node1", "node2"), ("node2", "node3"), ("node3", "node4"), ("node4", "node5"), ("node5", "node6"),
    ]
    pickup = steps[1].pobs[-1]
    assert (pickup.name, pickup.block, pickup.node, pickup.heading) == ("PICKUP", "block1", "node6", "west")
    assert all(p.step_index == 2 for p in steps[2].pobs)


def test_lower_case_steps_translate_the_same(translator: Translator) -> None:
    lower = [tuple(x.lower() for x in s) for s in FIG8_PLAN]
    steps = translator.translate_plan(lower, NodePose("node1", "north"))
    assert [p.name for s in steps for p in s.pobs] == FIG9_POBS


def test_reversal_is_two_right_turns(translator: Translator) -> None:
    s = translator.translate_step(("!MOVE", "ROBOT1", "NODE2", "NODE1"), NodePose("node2", "north"))
    assert [p.name for p in s.pobs] == ["TURN_RIGHT", "TURN_RIGHT", "FOLLOW_LINE"]
    assert s.pose_after == NodePose("node1", "south")


def test_move_from_the_wrong_node_is_a_world_mismatch(translator: Translator) -> None:
    with pytest.raises(WorldMismatchError, match="starts at node6, but the robot is at node1"):
        translator.translate_step(("!MOVE", "ROBOT1", "NODE6", "NODE11"), NodePose("node1", "north"))


def test_pickup_where_the_box_is_not(translator: Translator) -> None:
    with pytest.raises(WorldMismatchError, match="BLOCK1 is at node7"):
        translator.translate_step(
            ("!PICKUP", "ROBOT1", "BLOCK1"), NodePose("node6", "south"), cargo={"BLOCK1": "node7"}
        )


def test_pickup_at_a_turn_node(translator: Translator) -> None:
    with pytest.raises(TranslationError, match="node4 is not a cargo place"):
        translator.translate_step(("!PICKUP", "ROBOT1", "BLOCK1"), NodePose("node4", "south"))


@pytest.mark.parametrize(
    ("step", "message"),
    [
        (("!FLY", "ROBOT1", "NODE2"), "expected a step of !move, !pickup or !putdown"),
        (("!MOVE", "ROBOT2", "NODE1", "NODE2"), "is for ROBOT2, expected ROBOT1"),
        (("!MOVE", "ROBOT1", "NODE1"), r"expected \(!MOVE robot from to\)"),
        (("!PUTDOWN", "ROBOT1", "BLOCK1"), r"expected \(!PUTDOWN robot block place\)"),
        ((), "expected a plan step"),
    ],
)
def test_malformed_steps(translator: Translator, step: tuple[str, ...], message: str) -> None:
    with pytest.raises(TranslationError, match=message):
        translator.translate_step(step, NodePose("node1", "north"))


def test_long_plan_on_the_larger_map() -> None:
    m = wm.load_map("warehouse")
    t = Translator(m, "robot1")
    plan = [
        ("!MOVE", "ROBOT1", "N00", "N06"),
        ("!PICKUP", "ROBOT1", "BLOCK1"),
        ("!MOVE", "ROBOT1", "N06", "N64"),
        ("!PUTDOWN", "ROBOT1", "BLOCK1", "N64"),
    ]
    steps = t.translate_plan(plan, NodePose("n00", "north"), {"BLOCK1": "n06"})
    assert steps[-1].pose_after == NodePose("n64", "east")
    # Up the west aisle; along the ramp and down the east aisle.
    assert sum(p.name == "FOLLOW_LINE" for s in steps for p in s.pobs) == 6 + 5
