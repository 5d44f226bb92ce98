"""Wide ``:unordered`` root networks: the lead-indexed bookkeeping agrees with scanning.

The planner replaces and deletes tasks in a wide ``:unordered`` root
network through its *leads* (the one task of each element that replacing
can reach), kept beside the network and updated per step
(``shop.tasknet.replace_in_root`` / ``delete_in_root``).  SHOP2's way, kept
in ``replace_task_main_list`` / ``delete_task_top_list``, scans the network
element by element: the reference the lead-indexed path must agree with
exactly (the same network, the same top tasks), on generated networks with
equal tasks in several places, empty and one-element containers, and
``:ordered`` chains of every depth.  Nothing here needs SBCL or the SHOP2
sources.
"""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from shop import tasknet
from shop.model import IMMEDIATE, ORDERED, TASK, UNORDERED
from shop.tasknet import (
    delete_in_root,
    delete_task_top_list,
    get_top_tasks,
    replace_in_root,
    replace_task_main_list,
    replace_task_top_list,
)

_TASKS = [(TASK, "a"), (TASK, "b", "x"), (TASK, "c"), (TASK, IMMEDIATE, "d"), (TASK, "!e", "y")]

task_st = st.sampled_from(_TASKS)


def _net(children: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    lists = st.lists(children, min_size=0, max_size=4)
    return st.one_of(lists.map(lambda xs: (ORDERED, *xs)), lists.map(lambda xs: (UNORDERED, *xs)))


sub_st = st.recursive(task_st, _net, max_leaves=8)
wide_st = st.lists(sub_st, min_size=tasknet._WIDE, max_size=tasknet._WIDE + 12).map(lambda xs: (UNORDERED, *xs))
root_st = st.one_of(wide_st, st.tuples(st.just(ORDERED), wide_st, sub_st), st.tuples(st.just(UNORDERED), wide_st))


def _fresh(net: Any) -> Any:
    """The leads worked out from NET itself (what kept leads must equal)."""
    return tasknet._leads(net, None) if tasknet._is_wide(net) else None


@settings(max_examples=200, deadline=None)
@given(net=root_st, task=task_st, reduction=sub_st)
def test_replace_agrees_with_scanning(net: Any, task: Any, reduction: Any) -> None:
    expected, _found = replace_task_main_list(net, task, reduction)
    new, leads = replace_in_root(net, task, reduction, None)
    assert new == expected
    assert leads == _fresh(new)


@settings(max_examples=200, deadline=None)
@given(net=root_st, task=task_st)
def test_delete_agrees_with_scanning(net: Any, task: Any) -> None:
    top = get_top_tasks(net)
    expected = delete_task_top_list(top, net, task)
    new_top, new_net, leads = delete_in_root(top, net, task, None)
    assert (new_top, new_net) == expected
    assert leads == _fresh(new_net)


@settings(max_examples=150, deadline=None)
@given(net=wide_st, steps=st.lists(st.tuples(st.booleans(), task_st, sub_st), min_size=1, max_size=12))
def test_a_sequence_of_reductions_and_deletions_agrees(net: Any, steps: list[tuple[bool, Any, Any]]) -> None:
    """Leads handed from step to step (as from a search node to its child) go on giving the
    reference's networks, and stay equal to leads worked out afresh."""
    ref_net, ref_top = net, get_top_tasks(net)
    top = list(ref_top)
    leads = None
    for reduce, task, reduction in steps:
        if reduce:
            ref_net, _ = replace_task_main_list(ref_net, task, reduction)
            ref_top = replace_task_top_list(ref_top, task, reduction)
            net, leads = replace_in_root(net, task, reduction, leads)
            top = replace_task_top_list(top, task, reduction)
        else:
            ref_top, ref_net = delete_task_top_list(ref_top, ref_net, task)
            top, net, leads = delete_in_root(top, net, task, leads)
        assert net == ref_net
        assert top == ref_top
        assert leads == _fresh(net)


def test_the_first_equal_task_in_network_order_is_replaced() -> None:
    """Two equal tasks: the one an earlier element holds is replaced, even when it sits at the
    end of an :ordered chain inside an :unordered element (a complex element)."""
    t = (TASK, "a")
    filler = [(TASK, "f", str(i)) for i in range(tasknet._WIDE)]
    complex_first = (UNORDERED, (TASK, "c"), (ORDERED, t, (TASK, "z")))
    net = (UNORDERED, *filler[:3], complex_first, *filler[3:], t)
    expected, found = replace_task_main_list(net, t, (TASK, "r"))
    assert found
    new, _leads = replace_in_root(net, t, (TASK, "r"), None)
    assert new == expected
    assert new[4] == (UNORDERED, (TASK, "c"), (ORDERED, (TASK, "r"), (TASK, "z")))
    assert new[-1] == t


def _chain_st(depth: int) -> st.SearchStrategy[Any]:
    """An :ordered chain DEPTH levels deep ending in a task, each level of one to three
    elements (a one-element level is what deleting rebuilds differently)."""
    if depth == 0:
        return task_st
    return st.tuples(_chain_st(depth - 1), st.lists(task_st, min_size=0, max_size=2)).map(
        lambda fr: (ORDERED, fr[0], *fr[1]))


chains_st = st.lists(st.integers(0, 3).flatmap(_chain_st), min_size=tasknet._WIDE + 1,
                     max_size=tasknet._WIDE + 8).map(lambda xs: (UNORDERED, *xs))


@settings(max_examples=200, deadline=None)
@given(net=chains_st, task=task_st)
def test_deleting_behind_chains_agrees_with_scanning(net: Any, task: Any) -> None:
    """The chains before the element holding the task are kept when rebuilding them would
    give equal networks, and rebuilt (their one-element levels dropped) otherwise."""
    top = get_top_tasks(net)
    expected = delete_task_top_list(top, net, task)
    new_top, new_net, leads = delete_in_root(top, net, task, None)
    assert (new_top, new_net) == expected
    assert leads == _fresh(new_net)


narrow_st = st.tuples(st.lists(st.one_of(task_st, sub_st), min_size=0, max_size=3),
                      st.lists(sub_st, min_size=0, max_size=3)).map(
    lambda fr: (ORDERED, (ORDERED, *fr[0]), *fr[1]))


@settings(max_examples=300, deadline=None)
@given(net=narrow_st, task=task_st)
def test_deleting_in_ordered_root_networks_agrees_with_scanning(net: Any, task: Any) -> None:
    """An :ordered root whose first element is an :ordered network (what networks of
    :ordered methods are), the task first in it or not, empty levels included."""
    top = get_top_tasks(net)
    expected = delete_task_top_list(top, net, task)
    new_top, new_net, leads = delete_in_root(top, net, task, None)
    assert (new_top, new_net) == expected
    assert leads is None
