"""The compiled helpers the small problems' round added agree with the definitions they replace.

``shop.unify.ground`` is :func:`shop.terms.is_ground` without a Python call
per list (and without recursion); ``tasknet.get_immediate`` finds the first
``:immediate`` or ``!!INOP`` task by one loop instead of two ``list.index``
searches that raised when nothing was found; the planner's single-float cost
sums are made once per pair of values and must be what ``(+ a b)`` gives,
signed zeros included; the state's trail records a change as three flat
entries and still undoes every change in order.  Each is checked against a
reference written out here, on generated terms and lists, in whichever build
(compiled or source) is loaded.
"""

from __future__ import annotations

import math
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from shop.model import IMMEDIATE, INOP, TASK
from shop.planner import _add_cost
from shop.state import State
from shop.tasknet import get_immediate
from shop.terms import Dotted, LispString, SingleFloat, is_ground
from shop.unify import ground

_ATOMS: list[Any] = ["A", "?X", "?", "B?", LispString("?Y"), 1, 2.5, SingleFloat(1.0), ()]


def _terms() -> st.SearchStrategy[Any]:
    def lists(inner: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
        # short lists and long ones (16 or more: the ones remembered by identity)
        return st.one_of(st.lists(inner, max_size=4).map(tuple),
                         st.lists(inner, min_size=16, max_size=20).map(tuple),
                         st.tuples(st.lists(inner, min_size=1, max_size=3).map(tuple), inner).map(
                             lambda p: Dotted(p[0], p[1])))
    return st.recursive(st.sampled_from(_ATOMS), lists, max_leaves=40)


@settings(max_examples=400, deadline=None)
@given(_terms())
def test_ground_is_is_ground(term: Any) -> None:
    expected = is_ground(term)
    assert ground(term) is expected
    assert ground(term) is expected  # a second time: a long list's answer comes from the table


def test_a_long_list_found_not_ground_stays_not_ground_through_the_table() -> None:
    long_open = tuple(["A"] * 20 + ["?V"])
    assert not is_ground(long_open)  # remembered by identity
    assert not ground(long_open)
    assert not ground(("P", long_open))
    assert ground(("P", tuple(["A"] * 20)))


def test_deep_nesting_needs_no_recursion() -> None:
    deep: Any = "A"
    for _ in range(100_000):
        deep = (deep,)
    assert ground(deep)
    assert not ground(("?X",) + (deep,))


def _reference_immediate(top: list[Any]) -> Any:
    """The first task whose second element is :immediate or !!INOP (SHOP2's order), else None."""
    for t in top:
        if t[1] in (IMMEDIATE, INOP):
            return t
    return None


_TASKS = [(TASK, "A"), (TASK, IMMEDIATE, "A"), (TASK, INOP), (TASK, "B", "?X"), (TASK, IMMEDIATE, "B"),
          (TASK, ("NOT-A-NAME",)), (TASK, 3)]


@given(st.lists(st.sampled_from(range(len(_TASKS))), max_size=12))
def test_get_immediate_finds_the_first_immediate_or_inop_task(picks: list[int]) -> None:
    top = [_TASKS[i] for i in picks]
    assert get_immediate(top) is _reference_immediate(top)


def _single(x: float) -> SingleFloat:
    return SingleFloat(x)


@settings(max_examples=300)
@given(st.sampled_from([0, 1, 7, -3, 2**40]) | st.floats(width=32, allow_nan=False).map(_single),
       st.floats(width=32, allow_nan=False).map(_single) | st.sampled_from([0, 5]))
def test_single_float_cost_sums_are_those_of_lisp_plus(a: Any, b: Any) -> None:
    for _ in range(2):  # the second time from the table of sums made
        got = _add_cost(a, b)
        if type(a) is int and type(b) is int:
            assert got == a + b and type(got) is int
            continue
        want = SingleFloat(float(a) + float(b))
        assert type(got) is SingleFloat
        assert (math.isnan(got) and math.isnan(want)) or (
            float(got) == float(want) and math.copysign(1.0, got) == math.copysign(1.0, want))


def test_signed_zero_sums_keep_their_sign() -> None:
    assert math.copysign(1.0, _add_cost(SingleFloat(-0.0), SingleFloat(-0.0))) == -1.0
    assert math.copysign(1.0, _add_cost(SingleFloat(0.0), SingleFloat(-0.0))) == 1.0
    assert math.copysign(1.0, _add_cost(0, SingleFloat(-0.0))) == 1.0


@given(st.lists(st.tuples(st.booleans(), st.sampled_from(["A", "B", "C"]), st.sampled_from(["X", "Y"])),
                max_size=30), st.integers(0, 30))
def test_the_flat_trail_undoes_changes_back_to_any_tag(changes: list[tuple[bool, str, str]], cut: int) -> None:
    state = State([("P", "A", "X"), ("Q", "B")])
    snapshots = []
    for add, pred, arg in changes:
        snapshots.append((state.tag(), sorted(state.atoms())))
        atom = (pred, arg)
        if add:
            state.add(atom)
        else:
            state.delete(atom)
    snapshots.append((state.tag(), sorted(state.atoms())))
    tag, atoms = snapshots[min(cut, len(snapshots) - 1)]
    state.retract(tag)
    assert sorted(state.atoms()) == atoms  # (an undone deletion comes first in its predicate's order)
    assert state.tag() == tag
