"""``shop.tasknet.net_depth``, the count the planner bounds every task network by.

The planner keeps each network it makes within ``shop.stack.network_depth_limit``
levels, so that the compiled task-network functions, which recurse once per
level, never run past a thread's stack (tests/shop/test_shop_deep_proofs.py
plans such networks in child processes).  The count itself must be exact up
to its limit, and more than the limit past it, on any network: checked here
against a plain recursive definition, on networks drawn by Hypothesis.
"""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from shop.model import ORDERED, TASK, UNORDERED
from shop.tasknet import net_depth

A = (TASK, "!A", "x")
B = (TASK, "B", "y")


def reference_depth(net: Any) -> int:
    """The levels NET nests, by the definition: nothing 0, a task 1, a container one more than its deepest part."""
    if type(net) is not tuple or not net:
        return 0
    if net[0] == TASK:
        return 1
    return 1 + max([reference_depth(sub) for sub in net[1:]], default=0)


networks = st.recursive(
    st.sampled_from([A, B, ()]),
    lambda parts: st.tuples(st.sampled_from([ORDERED, UNORDERED]), st.lists(parts, max_size=4)).map(
        lambda kind_parts: (kind_parts[0], *kind_parts[1])),
    max_leaves=40,
)


@settings(max_examples=600, deadline=None)
@given(networks)
def test_the_count_is_the_definitions(net: Any) -> None:
    assert net_depth(net, 10**9) == reference_depth(net)


@settings(max_examples=600, deadline=None)
@given(networks, st.integers(min_value=0, max_value=9))
def test_past_its_limit_the_count_says_so(net: Any, limit: int) -> None:
    depth = reference_depth(net)
    counted = net_depth(net, limit)
    if depth <= limit:
        assert counted == depth
    else:
        assert limit < counted <= depth


def test_a_chain_far_deeper_than_any_stack_is_counted_without_recursion() -> None:
    net: Any = A
    for i in range(200_000):
        net = (ORDERED if i % 2 else UNORDERED, net, B)
    assert net_depth(net, 10**9) == 200_001
    assert 50 < net_depth(net, 50) <= 200_001
