"""Compiled preconditions (``shop.compiled``) agree with the general prover.

For a ground task the planner proves a precondition by a chain compiled for
the head's parameters being bound (``Prover.solve_bound``, ``Prover.rows_bound``);
the general prover (``Prover.solve_once``, ``Prover.satisfier_rows``) is the
reference.  Generated here: facts whose arguments mix symbols, integers,
single- and double-floats equal to them, -0.0, strings spelt like symbols and
lists (where Python's ``==`` and Lisp's EQUAL differ), goal lists of fact atoms,
atoms of axioms (with a ``:first`` branch and a ``not``; heads with a repeated
variable or a constant; one whose solutions leave a variable open; bodies
with ``forall`` and ``exists``), ground or binding variables, ``not``,
``forall``, ``exists`` and ``:first``; each compared in both modes for the same satisfiers in the same
order, the same solution and the same inference count.

Nothing here needs SBCL or the SHOP2 sources.
"""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shop
from shop.eql import fact_key
from shop.prover import Prover, goal_spec
from shop.state import State
from shop.unify import walk

_DOMAIN = """(defdomain d (
  (:- (h ?x ?y) ((f ?x ?y)) (:first (f ?y ?x)) ((g ?x) (g ?y)))
  (:- (k ?x) ((not (g ?x))))
  (:- (k ?x) ((f ?x ?x)))
  (:- (s ?x ?x) nil)
  (:- (s ?x a) ((g ?x)) ((f ?x b)))
  (:- (o ?x ?y) ((g ?x)))
  (:- (t ?x) ((forall (?u) (f ?x ?u) ((g ?u)))))
  (:- (t ?x) ((g ?x) (exists (?u) ((f ?u ?x)) ((not (k ?u))))))))"""

_VALUES = ("a", "b", "1", "1.0", "1.0d0", "0.0", "-0.0", '"a"', '"A"', "(a b)", "(a 1)", "(1.0 b)", "(1 b)")
_TERMS = ("?a", "?b", "?x", "?y", "?z", "a", "b", "1", "(a ?x)", "(?x ?y)", "(?a b)", "(?y 1)")


@st.composite
def _goal(draw: st.DrawFn) -> str:
    term = st.sampled_from(_TERMS)
    kind = draw(st.sampled_from(["f", "f", "g", "h", "k", "s", "o", "t", "not f", "not g", "not h", "not k",
                                 "not s", "not t", "forall", "exists"]))
    if kind in ("forall", "exists"):
        inner = draw(st.sampled_from(["(g ?w)", "(not (g ?w))", "(h ?w ?z)", "(t ?w)", "(s ?w ?a)"]))
        return f"({kind} (?w) (f {draw(term)} ?w) ({inner}))"
    negated = kind.startswith("not ")
    pred = kind.split()[-1]
    arity = {"f": 2, "g": 1, "h": 2, "k": 1, "s": 2, "o": 2, "t": 1}[pred]
    atom = f"({pred} {' '.join(draw(term) for _ in range(arity))})"
    return f"(not {atom})" if negated else atom


@st.composite
def _cases(draw: st.DrawFn) -> tuple[list[str], str, str, str]:
    value = st.sampled_from(_VALUES)
    facts = draw(st.lists(st.one_of(st.tuples(value, value).map(lambda ab: f"(f {ab[0]} {ab[1]})"),
                                    value.map(lambda a: f"(g {a})")), max_size=9, unique=True))
    goals = " ".join(draw(st.lists(_goal(), min_size=1, max_size=4)))
    pre = f"(:first {goals})" if draw(st.booleans()) else f"({goals})"
    return facts, pre, draw(value), draw(value)


def _prover(facts: list[Any]) -> Prover:
    return Prover(shop.read_domain(_DOMAIN), State(facts))


@settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(_cases())
def test_compiled_chains_find_the_general_provers_satisfiers(case: tuple[list[str], str, str, str]) -> None:
    facts = [shop.parse_sexpr(f) for f in case[0]]
    spec = goal_spec(shop.parse_sexpr(case[1]))
    params = ("?A", "?B")
    env = {"?A": shop.parse_sexpr(case[2]), "?B": shop.parse_sexpr(case[3])}
    free = [v for v in spec.variables if v not in params]
    compiled, general = _prover(facts), _prover(facts)
    rows = compiled.rows_bound(spec, params, dict(env), free)
    expected = general.satisfier_rows(spec, dict(env), False, free)
    assert [fact_key(r) for r in rows] == [fact_key(r) for r in expected], case  # EQUAL, not just ==
    assert compiled.inferences == general.inferences, case

    compiled, general = _prover(facts), _prover(facts)
    one = compiled.solve_bound(spec, params, dict(env))
    ref = general.solve_once(spec.goal_list, dict(env))
    assert (one is None) == (ref is None), case
    if one is not None and ref is not None:
        assert fact_key(tuple(walk(v, one) for v in free)) == fact_key(tuple(walk(v, ref) for v in free)), case
    assert compiled.inferences == general.inferences, case


def test_a_chain_keeps_lisp_types_apart_and_hands_other_goals_on() -> None:
    """1 and 1.0, a symbol and a string of its name, are equal in Python but not matched in
    Lisp; an ``eval`` after the fact lookups is proved by the general prover."""
    facts = [shop.parse_sexpr(f) for f in ('(f a 1.0)', '(f "A" 2)', "(f a (1 b))", "(f a 3)", "(g 1)")]
    spec = goal_spec(shop.parse_sexpr("((f ?a ?x) (eval (numberp '?x)))"))
    rows = _prover(facts).rows_bound(spec, ("?A",), {"?A": "A"}, ["?X"])
    assert rows == [(shop.parse_sexpr("1.0"),), (3,)]
    assert type(rows[0][0]) is type(shop.parse_sexpr("1.0"))
    spec = goal_spec(shop.parse_sexpr("((f ?a ?x))"))
    for value, rows in ((1, []), ('"A"', [(2,)]), ("a", [(shop.parse_sexpr("1.0"),), ((1, "B"),), (3,)])):
        assert _prover(facts).rows_bound(spec, ("?A",), {"?A": shop.parse_sexpr(str(value))}, ["?X"]) == rows
    spec = goal_spec(shop.parse_sexpr("((f ?x (?n ?y)) (g ?n))"))
    assert _prover(facts).rows_bound(spec, (), {}, ["?X", "?N", "?Y"]) == [("A", 1, "B")]
    spec = goal_spec(shop.parse_sexpr("((f ?x ?n) (not (f ?n ?n)) (g ?n))"))
    assert _prover(facts).rows_bound(spec, (), {}, ["?X", "?N"]) == _prover(facts).satisfier_rows(
        spec, {}, False, ["?X", "?N"])


def test_chains_know_every_logical_keyword_of_the_prover() -> None:
    """A goal headed by a logical keyword is never taken for a fact lookup."""
    from shop import compiled, prover

    assert set(compiled._KEYWORDS) == set(prover._KEYWORDS)


_BINDING_CASES = (
    "((forall (?w) (f a ?w) ((f ?w ?z))) (o ?z ?y) (g ?y))",
    "((forall (?w) (f a ?w) ((h ?w ?z))) (o ?z ?y) (g ?y))",
    "((exists (?w) (f ?w ?a) ((o ?w ?z) (f ?z ?q))) (h ?z ?q))",
    "((h ?a ?x) (t ?x) (s ?x ?y))",
    "(:first (h ?x ?y) (not (t ?y)) (o ?y ?z) (f ?z ?x))",
    "((o ?a ?z) (f ?z ?y) (s ?y ?z))",
    "((forall (?w) (h ?a ?w) ((exists (?v) (f ?w ?v) ((t ?v))))) (t ?b))",
)


def test_chains_through_axioms_and_quantifiers_leave_no_binding_behind() -> None:
    """A quantifier's conditions and an axiom's search bind variables of their own; none
    of them may be seen by the goals after (the general prover proves the conditions in a
    copy of the bindings, and undoes the search's)."""
    facts = [shop.parse_sexpr(f) for f in ("(f a b)", "(f b a)", "(f a a)", "(g a)", "(g b)", "(f b 1)",
                                           "(g 1)", "(f 1 b)")]
    for text in _BINDING_CASES:
        spec = goal_spec(shop.parse_sexpr(text))
        for a, b in (("A", "B"), ("B", "A"), ("A", "A"), (1, "B")):
            env = {"?A": a, "?B": b}
            free = [v for v in spec.variables if v not in env]
            compiled, general = _prover(facts), _prover(facts)
            rows = compiled.rows_bound(spec, ("?A", "?B"), dict(env), free)
            assert rows == general.satisfier_rows(spec, dict(env), False, free), (text, a, b)
            assert compiled.inferences == general.inferences, (text, a, b)
            compiled, general = _prover(facts), _prover(facts)
            one = compiled.solve_bound(spec, ("?A", "?B"), dict(env))
            ref = general.solve_once(spec.goal_list, dict(env))
            assert (one is None) == (ref is None), (text, a, b)
            if one is not None and ref is not None:
                assert [walk(v, one) for v in free] == [walk(v, ref) for v in free], (text, a, b)
            assert compiled.inferences == general.inferences, (text, a, b)


_TABLED = """(defdomain d (
  (:- (k ?x) ((not (g ?x))) ((f ?x ?x)))
  (:- (k ?x) (g ?x))
  (:- (r ?x ?y) ((f ?x ?z) (f ?z ?y)) ((g ?x) (g ?y)) (f ?y ?x) nil)
  (:- (r ?x ?y) ((k ?x) (f ?x ?y)))
  (:- (u ?x ?y) nil)
  (:- (w ?x ?y) ((g ?x)))))"""


@st.composite
def _table_cases(draw: st.DrawFn) -> tuple[list[str], str]:
    value = st.sampled_from(_VALUES)
    facts = draw(st.lists(st.one_of(st.tuples(value, value).map(lambda ab: f"(f {ab[0]} {ab[1]})"),
                                    value.map(lambda a: f"(g {a})")), max_size=9, unique=True))
    arg = st.one_of(value, st.sampled_from(["?p", "?q", "?p", "(a ?p)"]))
    pred = draw(st.sampled_from(["k", "r", "u", "w"]))
    arity = 1 if pred == "k" else 2
    return facts, f"({pred} {' '.join(draw(arg) for _ in range(arity))})"


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(_table_cases())
def test_compiled_tables_record_what_the_general_search_records(case: tuple[list[str], str]) -> None:
    """A tabled goal's rows (``Prover._table``) from the compiled branches are the rows the
    general search offers, in its order, at the same inference count."""
    from shop.prover import _PLACES
    from shop.terms import FRESH_MARK, term_variables

    domain = shop.read_domain(_TABLED)
    facts = [shop.parse_sexpr(f) for f in case[0]]
    goal = shop.parse_sexpr(case[1])
    variables = term_variables(goal)
    if not variables:
        return
    while len(_PLACES) < len(variables):
        _PLACES.append(f"?{FRESH_MARK}{len(_PLACES)}")
    places = _PLACES[:len(variables)]
    pattern = walk(goal, dict(zip(variables, places)))
    for ax in domain.axioms[goal[0]]:
        compiled, general = Prover(domain, State(facts)), Prover(domain, State(facts))
        rows = compiled._table_compiled(ax, pattern)
        found: list[Any] = []
        local: dict[str, Any] = {}

        def record(found: list[Any] = found, local: dict[str, Any] = local) -> bool:
            found.append(tuple(walk(v, local) for v in places))
            return False

        general._axiom_search(ax, pattern, (), 0, local, [], False, record)
        if rows is None:  # not compiled: only a goal with a variable twice or inside a list
            assert len(set(variables)) < sum(1 for a in pattern[1:] if a in places) or any(
                type(a) is tuple for a in pattern[1:]), case
            continue
        ground = all(not (type(x) is str and x[:1] == "?") for row in found for x in row)
        assert ground == all(not (type(x) is str and x[:1] == "?") for row in rows for x in row), case
        if ground:
            assert [fact_key(r) for r in rows] == [fact_key(r) for r in found], case
        assert len(rows) == len(found), case
        assert compiled.inferences == general.inferences, case
