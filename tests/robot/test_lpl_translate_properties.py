"""Property: replaying the POBs on the map's graph reaches what each step promised."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

import warehouse_maps as wm
from robot.lpl.heading import turn_left, turn_right
from robot.lpl.pose import NodePose
from robot.lpl.translate import Translator

MAPS = {name: wm.load_map(name) for name in ("forklift", "warehouse")}


def step_along(m: wm.WarehouseMap, node: str, heading: str) -> str:
    """Where FOLLOW_LINE from ``node`` facing ``heading`` must end: the track ahead."""
    ahead = [n for n in m.neighbours(node) if m.heading_between(node, n) == heading]
    assert len(ahead) == 1, f"FOLLOW_LINE at {node} facing {heading}: no single track ahead ({ahead})"
    return ahead[0]


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(sorted(MAPS)).flatmap(
    lambda name: st.tuples(
        st.just(name),
        st.sampled_from(wm.HEADINGS),
        st.lists(st.sampled_from(sorted(MAPS[name].nodes)), min_size=2, max_size=6),
    )
))
def test_replayed_pobs_follow_tracks_and_reach_each_goal(case: tuple[str, str, list[str]]) -> None:
    name, heading, nodes = case
    m = MAPS[name]
    plan = [("!MOVE", "ROBOT1", a.upper(), b.upper()) for a, b in zip(nodes, nodes[1:])]
    steps = Translator(m, "robot1").translate_plan(plan, NodePose(nodes[0], heading))
    node, facing = nodes[0], heading
    for translated, goal in zip(steps, nodes[1:]):
        for pob in translated.pobs:
            if pob.name == "FOLLOW_LINE":
                node = step_along(m, node, facing)
            elif pob.name == "TURN_RIGHT":
                facing = turn_right(facing)
            else:
                assert pob.name == "TURN_LEFT"
                facing = turn_left(facing)
            assert (pob.end_node, pob.heading) == (node, facing)
        assert node == goal
        assert translated.pose_after == NodePose(node, facing)
        # Never two turns in a row that cancel out, never a turn at the end of a move.
        names = [p.name for p in translated.pobs]
        assert not names or names[-1] == "FOLLOW_LINE"
        assert "TURN_LEFT" not in [b for a, b in zip(names, names[1:]) if a == "TURN_RIGHT"]


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(MAPS["forklift"].places)), st.sampled_from(wm.HEADINGS))
def test_handling_cargo_ends_facing_the_place(node: str, heading: str) -> None:
    m = MAPS["forklift"]
    t = Translator(m, "robot1")
    pickup = t.translate_step(("!PICKUP", "ROBOT1", "BLOCK9"), NodePose(node, heading))
    assert pickup.pose_after == NodePose(node, m.places[node].side)
    assert [p.name for p in pickup.pobs][-1] == "PICKUP" and len(pickup.pobs) <= 3
