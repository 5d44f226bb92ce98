"""Routing: shortest, unique on the paper's moves, deterministic on ties."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import warehouse_maps as wm
from robot.errors import NoRouteError
from robot.lpl.routing import MapIndex, count_shortest_paths, route

FORKLIFT = wm.load_map("forklift")
WAREHOUSE = wm.load_map("warehouse")


def test_paper_moves_follow_fig9() -> None:
    assert route(FORKLIFT, "node1", "node6", "north").nodes == (
        "node1", "node2", "node3", "node4", "node5", "node6",
    )
    assert route(FORKLIFT, "node6", "node11", "west").nodes == ("node6", "node5", "node4", "node10", "node11")


@pytest.mark.parametrize(("a", "b"), [("node1", "node6"), ("node6", "node11")])
def test_paper_moves_are_unique_shortest_paths(a: str, b: str) -> None:
    # Not decided by tie-breaking: the map itself admits only one shortest path.
    assert count_shortest_paths(FORKLIFT, a, b) == 1


def test_ties_prefer_fewer_turns_then_node_names() -> None:
    # n00 -> n23 on the larger map: several equal-length paths exist.
    assert count_shortest_paths(WAREHOUSE, "n00", "n23") > 1
    r1 = route(WAREHOUSE, "n00", "n23", "north")
    r2 = route(WAREHOUSE, "n00", "n23", "north")
    assert r1 == r2
    # Facing north: up the aisle first (one turn) beats east first (two).
    assert r1.nodes == ("n00", "n01", "n02", "n03", "n23") and r1.turns == 1
    # Facing east: along the bottom first is the one-turn path.
    r3 = route(WAREHOUSE, "n00", "n23", "east")
    assert r3.nodes == ("n00", "n20", "n21", "n22", "n23") and r3.turns == 1
    # No heading: equal lengths and no turns counted, so node names decide.
    assert route(WAREHOUSE, "n00", "n23").nodes == ("n00", "n01", "n02", "n03", "n23")


def test_start_equals_goal_is_an_empty_route() -> None:
    r = route(FORKLIFT, "node4", "node4", "east")
    assert r.nodes == ("node4",) and r.hops == ()


def test_unknown_symbols_raise_with_what_was_expected() -> None:
    with pytest.raises(NoRouteError, match="expected a node"):
        MapIndex(FORKLIFT).node_id("NODE99")
    assert MapIndex(FORKLIFT).node_id("NODE6") == "node6"


def _bfs_length(m: wm.WarehouseMap, a: str, b: str) -> float:
    import heapq

    best = {a: 0.0}
    q = [(0.0, a)]
    while q:
        d, n = heapq.heappop(q)
        if n == b:
            return d
        for x in m.neighbours(n):
            nd = d + m.distance_m(n, x)
            if nd < best.get(x, 1e9) - 1e-9:
                best[x] = nd
                heapq.heappush(q, (nd, x))
    raise AssertionError("unreachable")


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([FORKLIFT, WAREHOUSE]).flatmap(
        lambda m: st.tuples(st.just(m), st.sampled_from(sorted(m.nodes)), st.sampled_from(sorted(m.nodes)),
                            st.sampled_from(wm.HEADINGS))
    )
)
def test_every_route_is_a_shortest_track_path(case: tuple[wm.WarehouseMap, str, str, str]) -> None:
    m, a, b, heading = case
    r = route(m, a, b, heading)
    assert r.nodes[0] == a and r.nodes[-1] == b
    for here, nxt in r.hops:
        assert nxt in m.neighbours(here)
    assert r.length_m == pytest.approx(_bfs_length(m, a, b))


def test_all_pairs_routable_on_both_maps() -> None:
    for m in (FORKLIFT, WAREHOUSE):
        for a, b in itertools.combinations(sorted(m.nodes), 2):
            assert route(m, a, b).nodes[-1] == b
