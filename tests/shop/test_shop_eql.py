"""Terms told apart as SHOP2 tells them apart, by Lisp's EQUAL (``shop.eql``).

Python's ``1 == 1.0``, ``hash(1) == hash(1.0)`` and ``"A" == LispString("A")``
would merge values that SHOP2 keeps apart: 1, 1.0 (single) and 1.0d0, 1/2
and 0.5, -0.0 and 0.0, a string and the symbol of its name, lists holding
them.  Checked here against a plain reference (a scan with ``same``): keys,
the state's facts (add, delete, undo), ground lookups and the satisfiers of
goals through both the general prover and the compiled chains.  SHOP2's own
answers for the same cases are recorded in ``data/lisp_domains/eql.lisp``
(``test_shop_lisp_domains.py``).  Nothing here needs SBCL.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shop
from shop.eql import fact_key, same, typed_key
from shop.prover import Prover, goal_spec
from shop.state import State
from shop.terms import LispString, SingleFloat

_SCALARS: list[Any] = ["A", "B", LispString("A"), LispString("a"), 1, 0, 2, SingleFloat(1.0), 1.0, SingleFloat(0.0),
                       SingleFloat(-0.0), 0.0, -0.0, Fraction(1, 2), 0.5, SingleFloat(0.5), ()]


def _terms() -> st.SearchStrategy[Any]:
    return st.recursive(st.sampled_from(_SCALARS), lambda inner: st.lists(inner, max_size=3).map(tuple),
                        max_leaves=5)


def _lisp_equal(a: Any, b: Any) -> bool:
    """The reference: Lisp's EQUAL on these values, written out from its definition."""
    if type(a) is tuple or type(b) is tuple:
        return (type(a) is tuple and type(b) is tuple and len(a) == len(b)
                and all(_lisp_equal(x, y) for x, y in zip(a, b)))
    if type(a) is not type(b):
        return False
    if type(a) in (float, SingleFloat):
        return repr(float(a)) == repr(float(b))  # the same float, its sign included
    return bool(a == b)


@settings(max_examples=300, deadline=None, database=None)
@given(_terms(), _terms())
def test_keys_are_equal_exactly_for_equal_terms(a: Any, b: Any) -> None:
    assert same(a, b) == _lisp_equal(a, b)
    assert (typed_key(a) == typed_key(b)) == _lisp_equal(a, b)
    if type(a) is tuple and type(b) is tuple:
        assert (fact_key(a) == fact_key(b)) == _lisp_equal(a, b)


def test_symbols_and_integers_are_their_own_keys() -> None:
    atom = ("ON", "A", 1, ("B", 2))
    assert fact_key(atom) is atom


def _atoms() -> st.SearchStrategy[tuple[Any, ...]]:
    return st.tuples(st.sampled_from(_SCALARS), st.sampled_from(_SCALARS[:8])).map(lambda ab: ("F", *ab))


def _holds(facts: list[tuple[Any, ...]], atom: tuple[Any, ...]) -> bool:
    return any(_lisp_equal(f, atom) for f in facts)


@settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_atoms(), max_size=8), st.lists(st.tuples(st.booleans(), _atoms()), max_size=8), _atoms())
def test_the_state_keeps_facts_apart_by_equal(initial: list[tuple[Any, ...]],
                                              changes: list[tuple[bool, tuple[Any, ...]]],
                                              probe: tuple[Any, ...]) -> None:
    state = State(initial)
    reference: list[tuple[Any, ...]] = []
    for atom in initial:
        reference = [f for f in reference if not _lisp_equal(f, atom)] + [atom]
    before = state.atoms()
    tag = state.tag()
    for adding, atom in changes:
        if adding:
            state.add(atom)
            if not _holds(reference, atom):
                reference.append(atom)
        else:
            state.delete(atom)
            reference = [f for f in reference if not _lisp_equal(f, atom)]
        assert len(state.atoms()) == len(reference)
        assert all(_holds(reference, f) for f in state.atoms())
        assert (probe in state) == _holds(reference, probe)
    state.retract(tag)  # the same facts again (a deleted one comes back first, as in SHOP2)
    assert sorted(repr(fact_key(f)) for f in state.atoms()) == sorted(repr(fact_key(f)) for f in before)


def _layout(state: State) -> Any:
    """Everything of STATE's facts that enumeration reads: each predicate's and each index bucket's
    facts in order."""
    return ([(p, list(d.values())) for p, d in state.by_pred.items()],
            sorted((repr(k), [repr(f) for f in b.values()]) for k, b in state.index.items()))


def _indexed_atoms() -> st.SearchStrategy[tuple[Any, ...]]:
    arg = st.one_of(st.sampled_from(_SCALARS[:8]), st.lists(st.sampled_from(_SCALARS[:4]), max_size=2).map(tuple))
    return st.tuples(st.sampled_from(["F", "G"]), arg, arg).map(lambda t: t[:2] if t[0] == "G" else t)


@settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_indexed_atoms(), max_size=8), st.lists(_indexed_atoms(), max_size=4))
def test_renewing_facts_is_deleting_them_and_undoing_that(initial: list[tuple[Any, ...]],
                                                          atoms: list[tuple[Any, ...]]) -> None:
    """State.renew (a protection violated by compiled effects) leaves each predicate and index
    bucket in the order that deleting the atoms in turn and retracting leaves."""
    firsts: dict[Any, tuple[Any, ...]] = {}
    for a in atoms:
        firsts.setdefault(fact_key(a), a)
    atoms = list(firsts.values())
    renewed = State(initial)
    renewed.renew(atoms, [fact_key(a) for a in atoms])
    reference = State(initial)
    tag = reference.tag()
    for a in atoms:
        reference.delete(a)
    reference.retract(tag)
    assert _layout(renewed) == _layout(reference)
    assert renewed.trail == []


_DOMAIN = shop.read_domain("(defdomain d ((:- (ax ?x) ((f ?x ?y)))))")


def _rows(facts: list[tuple[Any, ...]], goal: str, env: dict[str, Any], compiled: bool) -> list[tuple[Any, ...]]:
    spec = goal_spec(shop.parse_sexpr(goal))
    prover = Prover(_DOMAIN, State(facts))
    free = [v for v in spec.variables if v not in env]
    if compiled:
        return prover.rows_bound(spec, tuple(env), dict(env), free)
    return prover.satisfier_rows(spec, dict(env), False, free)


@settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_atoms(), max_size=8), st.sampled_from(_SCALARS[:8]), st.sampled_from(_SCALARS[:8]),
       st.booleans())
def test_goals_find_the_facts_equal_to_them(facts: list[tuple[Any, ...]], a: Any, b: Any, compiled: bool) -> None:
    stored: list[tuple[Any, ...]] = []
    for atom in facts:
        stored = [f for f in stored if not _lisp_equal(f, atom)] + [atom]
    # a ground goal: one lookup
    assert bool(_rows(facts, "((f ?a ?b))", {"?A": a, "?B": b}, compiled)) == _holds(stored, ("F", a, b))
    # a bound first argument: the facts whose first argument is EQUAL to it, each second argument once
    expected: list[Any] = []
    for f in stored:
        if _lisp_equal(f[1], a) and not any(_lisp_equal(f[2], x) for x in expected):
            expected.append(f[2])
    rows = _rows(facts, "((f ?a ?y))", {"?A": a}, compiled)
    assert [fact_key(r) for r in rows] == [fact_key((x,)) for x in expected]
    # all the facts: rows EQUAL to an earlier one dropped, no other
    rows = _rows(facts, "((f ?x ?y))", {}, compiled)
    assert [fact_key(r) for r in rows] == [fact_key(f[1:]) for f in stored]
    # through an axiom (the general prover's search)
    axiom_rows = _rows(facts, "((ax ?x))", {}, compiled)
    firsts: list[Any] = []
    for f in reversed(stored):  # the axiom's answers merged as SHOP2 merges them
        if not any(_lisp_equal(f[1], x) for x in firsts):
            firsts.append(f[1])
    assert sorted(map(repr, map(typed_key, (r[0] for r in axiom_rows)))) == sorted(map(repr, map(typed_key, firsts)))


def test_lists_are_compared_element_by_element() -> None:
    facts = [("L", (1, "B"), "X"), ("L", (SingleFloat(1.0), "B"), "Y")]
    for compiled in (False, True):
        assert _rows(facts, "((l ?a ?z))", {"?A": (1, "B")}, compiled) == [("X",)]
        assert _rows(facts, "((l ?a ?z))", {"?A": (1.0, "B")}, compiled) == []
        assert _rows(facts, "((l (?n b) ?z))", {}, compiled) == [(1, "X"), (SingleFloat(1.0), "Y")]
        assert [type(r[0]) for r in _rows(facts, "((l (?n b) ?z))", {}, compiled)] == [int, SingleFloat]
        assert _rows(facts, "((l (?n ?m) y) (l (?n ?m) ?z))", {}, compiled) == [(SingleFloat(1.0), "B", "Y")]
