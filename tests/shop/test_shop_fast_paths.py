"""The fast paths agree with the general ones, on generated domains and goals.

The planner reduces a ground task by a precomputed plan (``shop.fastpath``)
where it can; with ``fast_paths=False`` it takes the general path for every
task.  Both must find the same plans, trees, expansions and inferences, or
stop with the same error.  The prover's one solver matches facts
position by position when every argument is a variable or ground and by full
matching otherwise; its satisfiers are checked here against a brute-force
enumeration of SHOP2's order, written independently in this file.

Nothing here needs SBCL or the SHOP2 sources.
"""

from __future__ import annotations

import itertools
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shop
from shop.planner import Planner
from shop.prover import Prover
from shop.state import State

_CONSTANTS = ("a", "b", "c")

# -- the planner: fast paths against the general path ------------------------------

_OPERATOR_PRES = ["()", "((p ?x))", "((q ?x ?y))", "((not (p ?x)))", "(:first (q ?x ?y))",
                  "((assign ?y (+ 1 2)))", "((r (?x ?y)))", "((or (p ?x) (q ?x ?y)))",
                  "(:sort-by ?y (q ?x ?y))"]
_EFFECTS = ["()", "((p ?x))", "((q ?x ?y))", "((q ?x ?x))", "((r (?x ?x)))", "((p ?x) (p ?y) (p a))",
            "((q ?x ?y) (q ?y ?x) (p ?x))", "((forall (?z) ((q ?x ?z)) ((q ?x ?z))))", "((:protection (p ?x)))",
            "((p ?x) (p ?x))", "((p 1) (p 1.0) (p 1))", "((q ?x 1.0) (q ?x 1))", "((q ?x ?y) (:protection (q ?x ?y)))",
            "((:protection (p ?x)) (p ?y) (:protection (p ?x)))", "((:protection (p ?y)) (:protection ?x))",
            "((q ?x ?y) (q ?y ?x) (:protection (q a ?y)) (q ?x ?y))"]
_COSTS = ["", "5", "(+ 1 2)", "0.5"]
_METHOD_PRES = ["()", "((p ?x))", "((q ?x ?y))", "(:first (q ?x ?y))", "(:sort-by ?y #'> (q ?x ?y))",
                "((not (q ?x ?x)))", "((r (?x ?y)))", "((setof ?y (q ?x ?y) ?y))"]


# effect lists handed to !op4, whose deletions or additions are its argument ?g, as (!assert ?g)
_LISTED = ["()", "((p a))", "((p a) (p a) (q a b))", "((q a 1) (q a 1.0) (:protection (p a)) (q a 1))",
           "((:protection (p a)) (p b) (:protection (p a)))", "((:protection (p 1)) (:protection (p 1.0)))",
           "(fail)", "(p a)", "((forall () ((p a)) ((q a a))))", "((:protection (p a) (p b)))", "a"]


def _task(draw: st.DrawFn, variables: list[str], compound: list[str]) -> str:
    name = draw(st.sampled_from(["!op1", "!op2", "!op3", "!op4", *compound]))
    if name == "!op4":
        return f"(!op4 {draw(st.sampled_from(_LISTED))})"
    arg = draw(st.sampled_from(variables + list(_CONSTANTS)))
    return f"({name} {arg})" if name != "!op2" else f"({name} {arg} {draw(st.sampled_from(variables))})"


@st.composite
def planning_problems(draw: st.DrawFn) -> str:
    """Operators !op1 (one argument), !op2 (two), !op3 (one, a cost of its own), !op4 (its argument
    its deletions or additions, as (!assert ?g));
    methods for m1 (primitives only) and m0 (primitives and m1), with free
    variables in their networks; a state of p, q and r facts; ground tasks."""
    ops = []
    for name, params in (("!op1", "?x"), ("!op2", "?x ?y"), ("!op3", "?x")):
        pre, dels, adds = (draw(st.sampled_from(c)) for c in (_OPERATOR_PRES, _EFFECTS, _EFFECTS))
        ops.append(f"(:operator ({name} {params}) {pre} {dels} {adds} {draw(st.sampled_from(_COSTS))})")
    dels, adds = draw(st.sampled_from([("?g", "()"), ("()", "?g"), ("?g", "((p a))"), ("((p a))", "?g")]))
    ops.append(f"(:operator (!op4 ?g) {draw(st.sampled_from(_OPERATOR_PRES[:3]))} {dels} {adds} 0)")
    methods = []
    for level, compound in (("m1", []), ("m0", ["m1"])):
        for _ in range(draw(st.integers(1, 2))):
            branches = []
            for _ in range(draw(st.integers(1, 2))):
                tasks = [_task(draw, ["?x", "?y", "?w"], compound) for _ in range(draw(st.integers(0, 3)))]
                kind = draw(st.sampled_from([":ordered", ":unordered"]))
                branches.append(f"{draw(st.sampled_from(_METHOD_PRES))} ({kind} {' '.join(tasks)})")
            methods.append(f"(:method ({level} ?x) {' '.join(branches)})")
    facts = draw(st.lists(st.sampled_from(
        [f"(p {x})" for x in _CONSTANTS] + [f"(q {x} {y})" for x in _CONSTANTS for y in _CONSTANTS]
        + [f"(r ({x} {y}))" for x in _CONSTANTS for y in _CONSTANTS] + ["(p 1)", "(p 1.0)", "(q a 1.0)"]),
        max_size=8, unique=True))
    tasks = [draw(st.sampled_from([f"(m0 {x})" for x in _CONSTANTS] + [f"(m1 {x})" for x in _CONSTANTS]
                                  + [f"(!op1 {x})" for x in _CONSTANTS]))
             for _ in range(draw(st.integers(1, 3)))]
    return (f"(defdomain d ({' '.join(ops + methods)}))\n"
            f"(defproblem p d ({' '.join(facts)}) (:{draw(st.sampled_from(['ordered', 'unordered']))} "
            f"{' '.join(tasks)}))")


def _outcome(text: str, fast_paths: bool) -> Any:
    lib = shop.read_library([text], check=False)
    planner = Planner(lib.domains["D"], lib.problems["P"], which="all", time_limit_s=30, fast_paths=fast_paths)
    try:
        result = planner.run()
    except shop.ShopError as exc:
        return type(exc).__name__, str(exc)
    assert not result.timed_out
    return ([(p.full_steps, p.costs, [n.to_sexpr() for n in p.tree]) for p in result.plans],
            result.stats.expansions, result.stats.inferences)


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_fast_paths_plan_as_the_general_path_does(text: str) -> None:
    assert _outcome(text, True) == _outcome(text, False), text


def _protection_sets(planner: Planner) -> list[Any]:
    """Protections to apply operators under: none, each fact of the state once (so deleting
    one is a violation unless it is added back), every other fact twice, and an atom
    that does not hold with a stored one."""
    facts = planner.state.atoms()
    return [(), tuple((f, 1) for f in facts), tuple((f, 2) for f in facts[::2]),
            ((("P", 1.0), 1), *[(f, 1) for f in facts[-1:]])]


def _applications(text: str, fast_paths: bool, protected: bool = False) -> list[Any]:
    """Every operator applied to every ground task of its arity, one at a time: what
    it returned and the state's facts in SHOP2's order, after applying and after undoing.
    PROTECTED: under each of :func:`_protection_sets`, each with a planner of its own (a
    violation reorders the state as applying and undoing does)."""
    lib = shop.read_library([text], check=False)
    domain = lib.domains["D"]
    out: list[Any] = []
    for n in range(4 if protected else 1):
        planner = Planner(domain, lib.problems["P"], fast_paths=fast_paths)
        prot = _protection_sets(planner)[n]
        for op in domain.operators.values():
            values = [shop.parse_sexpr(e) for e in _LISTED] if op.name == "!OP4" else [
                c.upper() for c in _CONSTANTS] + [1, 1.0]
            for args in itertools.product(values, repeat=op.arity):
                try:
                    applied = planner.apply_operator(op, (op.head[0], *args), {}, prot)
                except shop.ShopError as exc:
                    out.append((type(exc).__name__, str(exc)))
                    continue
                if applied is None:
                    out.append((None, planner.state.atoms()))
                    continue
                out.append((applied.step, applied.cost, applied.protections, applied.delta, planner.state.atoms()))
                planner.state.retract(applied.tag)
                out.append(planner.state.atoms())
    return out


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_fast_paths_change_the_state_as_the_general_path_does(text: str) -> None:
    assert _applications(text, True) == _applications(text, False), text


@settings(max_examples=100, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_fast_paths_keep_protections_as_the_general_path_does(text: str) -> None:
    """Effects applied under protections: the same violations, protections left and state order
    (the compiled effects of shop.operators check protected deletions before changing anything)."""
    assert _applications(text, True, True) == _applications(text, False, True), text


# -- the prover: satisfiers against a brute-force enumeration ---------------------------

_ATOM_VARS = ("?x", "?y", "?z")


@st.composite
def atom_args(draw: st.DrawFn) -> str:
    simple = st.sampled_from(_ATOM_VARS + _CONSTANTS)
    return draw(st.one_of(simple, st.lists(simple, min_size=1, max_size=2).map(lambda xs: f"({' '.join(xs)})")))


@st.composite
def conjunctions(draw: st.DrawFn) -> tuple[list[str], list[str]]:
    """Facts of f/2 (arguments symbols or lists) and a conjunction of f-goals over ?x ?y ?z."""
    ground = st.one_of(st.sampled_from(_CONSTANTS),
                       st.lists(st.sampled_from(_CONSTANTS), min_size=1, max_size=2)
                       .map(lambda xs: f"({' '.join(xs)})"))
    facts = draw(st.lists(st.tuples(ground, ground).map(lambda ab: f"(f {ab[0]} {ab[1]})"),
                          max_size=8, unique=True))
    goals = draw(st.lists(st.tuples(atom_args(), atom_args()).map(lambda ab: f"(f {ab[0]} {ab[1]})"),
                          min_size=1, max_size=3))
    return facts, goals


def _bind(pattern: Any, value: Any, env: dict[str, Any]) -> dict[str, Any] | None:
    """Match PATTERN (variables allowed) against ground VALUE: the extended bindings, or None."""
    if type(pattern) is str and pattern.startswith("?"):
        if pattern in env:
            return env if env[pattern] == value else None
        return {**env, pattern: value}
    if type(pattern) is tuple:
        if type(value) is not tuple or len(value) != len(pattern):
            return None
        for p, v in zip(pattern, value):
            bound = _bind(p, v, env)
            if bound is None:
                return None
            env = bound
        return env
    return env if pattern == value else None


def _reference(facts: list[Any], goals: list[Any], first: bool) -> list[dict[str, Any]]:
    """SHOP2's order for a conjunction of atoms: depth first, each goal's facts
    newest-first for one satisfier and oldest-first for all; repeats dropped."""
    order = list(reversed(facts)) if first else list(facts)

    def solve(i: int, env: dict[str, Any]) -> list[dict[str, Any]]:
        if i == len(goals):
            return [env]
        out = []
        for fact in order:
            bound = _bind(goals[i][1:], fact[1:], env)
            if bound is not None:
                out.extend(solve(i + 1, bound))
        return out

    variables = shop.terms.goal_variables(tuple(goals))
    seen: list[dict[str, Any]] = []
    for env in solve(0, {}):
        row = {v: env[v] for v in variables}
        if row not in seen:
            seen.append(row)
    return seen[:1] if first else seen


@settings(max_examples=200, deadline=None, database=None)
@given(conjunctions())
def test_satisfiers_are_shop2s_in_both_modes(case: tuple[list[str], list[str]]) -> None:
    facts = [shop.parse_sexpr(f) for f in case[0]]
    goals = tuple(shop.parse_sexpr(g) for g in case[1])
    domain = shop.read_domain("(defdomain d ())")
    prover = Prover(domain, State(facts))
    for first in (True, False):
        assert prover.find_satisfiers(goals, just_one=first) == _reference(facts, list(goals), first)


def test_a_rest_variable_head_takes_the_general_path_and_plain_heads_keep_theirs() -> None:
    from shop.fastpath import method_plan, op_plan

    dom = shop.read_domain(_REST_DOMAIN)
    assert op_plan(dom.operators["!PAIR"]) is not None and method_plan(dom.methods["GO"][0]) is not None
    assert op_plan(dom.operators["!DO-IT"]) is None and method_plan(dom.methods["RELAY"][0]) is None
    prob = shop.read_problems("(defproblem p rest () ((go) (!pair a b)))")["P"]
    fast = Planner(dom, prob).run().plans[0].steps
    assert fast == Planner(dom, prob, fast_paths=False).run().plans[0].steps
    assert fast == (("!DO-IT",), ("!DO-IT", "A"), ("!PAIR", "A", "B"))


_REST_DOMAIN = """(defdomain rest ((:operator (!do-it . ?args) () () ()) (:operator (!pair ?x ?y) () () ())
  (:method (relay . ?args) () ((!do-it . ?args))) (:method (go) () ((relay) (relay a)))))"""


_PROTECT_DOMAIN = """(defdomain guard ((:operator (!protect ?x) () () ((:protection (p ?x))))
  (:operator (!unprotect ?x) () ((:protection (p ?x))) ()) (:operator (!take ?x) () ((p ?x)) ())
  (:operator (!mark ?x) () () ((q ?x))) (:method (m ?x) () ((!take ?x))) (:method (m ?x) () ((!mark ?x)))
  (:method (top ?x ?y) () ((!protect ?x) (!protect ?y) (m ?x) (!unprotect ?x) (m ?x) (m ?y)))))"""


def test_a_protection_added_by_compiled_effects_holds_below_the_operator() -> None:
    """!protect's protection is kept with the protections it makes (shop.operators works out their
    atoms from the ones before): the !take of (p a) under it fails, the one after !unprotect not."""
    from shop.operators import ground_effects

    dom = shop.read_domain(_PROTECT_DOMAIN)
    assert all(ground_effects(op) is not None for op in dom.operators.values())
    prob = shop.read_problems("(defproblem p guard ((p a) (p b)) ((top a b)))")["P"]
    fast = Planner(dom, prob).run().plans[0].steps
    assert fast == Planner(dom, prob, fast_paths=False).run().plans[0].steps
    assert fast == (("!PROTECT", "A"), ("!PROTECT", "B"), ("!MARK", "A"), ("!UNPROTECT", "A"), ("!TAKE", "A"),
                    ("!MARK", "B"))


def test_deleting_the_protection_of_a_symbol_is_deleting_a_protection_never_held() -> None:
    # (:protection ?x) with ?x a symbol: no protection is counted for it, so SHOP2's
    # DELETE-PROTECTION leaves none; the compiled core must take the symbol as any term
    text = """(defdomain d ((:operator (!op2 ?x ?y) () ((:protection (p ?y)) (:protection ?x)) ())))
              (defproblem p d () ((!op2 a b)))"""
    lib = shop.read_library([text], check=False)
    domain = lib.domains["D"]
    for fast in (True, False):
        planner = Planner(domain, lib.problems["P"], fast_paths=fast)
        applied = planner.apply_operator(domain.operators["!OP2"], ("!OP2", "A", "B"), {}, ((("P", "C"), 1),))
        assert applied is not None and applied.protections == () and applied.step == ("!OP2", "A", "B")
