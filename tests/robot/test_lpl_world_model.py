"""The world model and the REQUEST PLAN it builds (paper, Fig. 4 and Fig. 7)."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from clamr import codec
from robot.errors import BadTaskError, WorldMismatchError
from robot.lpl.pose import NodePose
from robot.lpl.request import build_request
from robot.lpl.terms import parse_atom
from robot.lpl.world_model import WorldModel

FORKLIFT = wm.load_map("forklift")
TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")


def test_relevant_facts_are_the_fig7_state() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    assert world.relevant_facts([TASK]) == [
        ("FREE", "NODE11"),
        ("BLOCKLOC", "BLOCK1", "NODE6"),
        ("HOLDING", "ROBOT1", "NOTHING"),
        ("AT", "ROBOT1", "NODE1"),
    ]


def test_request_plan_message_is_the_design_contract() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    message = build_request(world, [TASK]).to_message(id="r1-7", sender="robot1", receiver="workstation")
    assert codec.encode_text(message) == (
        "(REQUEST :sender robot1 :receiver workstation :id r1-7 :action PLAN"
        " :params (:domain forklift :problem example"
        " :state ((free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1))"
        " :tasks ((unload robot1 block1 node11))))"
    )


def test_full_facts_list_every_free_place() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    free = [f[1] for f in world.facts() if f[0] == "FREE"]
    assert len(free) == len(FORKLIFT.places) - 1 and "NODE6" not in free


def test_steps_update_the_beliefs() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    world.apply_step(("!MOVE", "ROBOT1", "NODE1", "NODE6"), NodePose("node6", "south"))
    world.apply_step(("!PICKUP", "ROBOT1", "BLOCK1"), NodePose("node6", "west"))
    assert world.holding == "BLOCK1" and "BLOCK1" not in world.cargo
    assert ("FREE", "NODE6") in world.facts()
    world.apply_step(("!MOVE", "ROBOT1", "NODE6", "NODE11"), NodePose("node11", "west"))
    world.apply_step(("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"), NodePose("node11", "south"))
    assert world.cargo == {"BLOCK1": "node11"} and world.holding == "NOTHING"
    assert world.pose == NodePose("node11", "south")
    assert ("FREE", "NODE11") not in world.facts()


def test_observations_correct_the_beliefs() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    world.observe_missing("block1")
    world.observe_box("block1", "node7")
    assert world.relevant_facts([TASK])[1] == ("BLOCKLOC", "BLOCK1", "NODE7")


def test_parse_atom_accepts_the_cli_form() -> None:
    assert parse_atom("(unload robot1 block1 node11)") == TASK
    assert parse_atom("  (Unload  Robot1 block1 NODE11) ") == TASK


@pytest.mark.parametrize("text", ["unload robot1", "(unload (robot1))", "()", "(unload robot1 #.(evil))", "(a b|c)"])
def test_parse_atom_rejects_bad_tasks(text: str) -> None:
    with pytest.raises(BadTaskError, match="expected"):
        parse_atom(text)


def test_check_task_rejects_unknown_names() -> None:
    world = WorldModel.from_map(FORKLIFT, "robot1")
    world.check_task(TASK)
    with pytest.raises(WorldMismatchError, match="NODE99 is not a robot, node or box"):
        world.check_task(("UNLOAD", "ROBOT1", "BLOCK1", "NODE99"))
