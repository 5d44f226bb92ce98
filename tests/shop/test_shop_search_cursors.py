"""The search by cursors agrees with the search by generators.

A plain :class:`~shop.planner.Planner` searches by cursors: only a node that
may still offer a child keeps one on the stack, and going back to it undoes
every state change and task binding made since (``shop/planner.py``'s
docstring).  A subclass that overrides a per-node hook (as the observed
planner of ``shop.observe`` does) searches by generators, one per open node,
each undoing its own child's change.  Both must visit the same nodes in the
same order: the same plans, trees, expansions and inferences, the same error,
the same output of the domain's Lisp printers, and after a search that ran
out of nodes, the state it started from.  The reference here is a subclass
whose ``_visit`` only hands on to the planner's own.
"""

from __future__ import annotations

import io
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shop_suites import SKIP_REASON, available, cases
from test_shop_fast_paths import planning_problems

import shop
from shop.planner import Planner, _Node


class _ByGenerators(Planner):
    """The same planner, searching by generators (it overrides a per-node hook)."""

    def _visit(self, node: _Node) -> Any:
        return super()._visit(node)


def _outcome(planner: Planner) -> Any:
    try:
        result = planner.run()
    except shop.ShopError as exc:
        return type(exc).__name__, str(exc)
    assert not result.timed_out
    return ([(p.full_steps, p.costs, p.depth, [n.to_sexpr() for n in p.tree]) for p in result.plans],
            result.stats.expansions, result.stats.inferences)


def _both(domain: Any, problem: Any, **options: Any) -> tuple[Any, Any]:
    cursors = Planner(domain, problem, **options)
    generators = _ByGenerators(domain, problem, **options)
    assert cursors._cursors and not generators._cursors
    return _outcome(cursors), _outcome(generators)


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems(), st.sampled_from(["first", "all", "shallowest", "all-shallowest"]), st.booleans(),
       st.sampled_from([False, True]))
def test_cursors_plan_as_generators_do(text: str, which: str, fast_paths: bool, optimize: bool) -> None:
    lib = shop.read_library([text], check=False)
    domain, problem = lib.domains["D"], lib.problems["P"]
    ours, reference = _both(domain, problem, which=which, fast_paths=fast_paths, optimize_cost=optimize,
                            time_limit_s=30)
    assert ours == reference, text


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_an_exhausted_search_leaves_the_state_and_bindings_as_the_generators_do(text: str) -> None:
    # the same facts as before, in the order the undos left them (an undone deletion
    # puts its fact first, as SHOP2's state does), and no task binding left
    lib = shop.read_library([text], check=False)
    domain, problem = lib.domains["D"], lib.problems["P"]
    after = []
    for cls in (Planner, _ByGenerators):
        planner = cls(domain, problem, which="all", time_limit_s=30)
        before = planner.state.atoms()
        try:
            planner.run()
        except shop.ShopError:
            return
        assert sorted(planner.state.atoms(), key=repr) == sorted(before, key=repr)   # facts may mix symbols and numbers
        assert planner.tenv == {}
        after.append(planner.state.atoms())
    assert after[0] == after[1]


def test_variables_bound_by_reductions_and_steps_are_unbound_on_backtracking() -> None:
    # ?y is bound by the operator below the first method of (get ?y), and by the head
    # of the second: the second plan must not see the first one's binding
    text = """(defdomain d (
      (:operator (!pick ?x) ((item ?x)) () ((picked ?x)))
      (:operator (!use ?x) ((picked ?x)) () ())
      (:method (get ?x) () ((!pick ?x)))
      (:method (get a) () ((!pick a)))
      (:method (top) () (:ordered (get ?y) (!use ?y)))))
      (defproblem p d ((item a) (item b)) ((top)))"""
    lib = shop.read_library([text], check=False)
    ours, reference = _both(lib.domains["D"], lib.problems["P"], which="all")
    assert ours == reference
    plans = [steps for steps, *_rest in ours[0]]
    assert plans == [(("!PICK", "B"), ("!USE", "B")), (("!PICK", "A"), ("!USE", "A"))]


_PRINTING = """(defdomain printing (
  (:operator (!step ?x) ((at ?x)) ((at ?x)) ((done ?x)))
  (:method (go ?x)
    ((eval (print-current-state)) (eval (progn (format t "going to ~a~%" '?x) t)))
    ((report) (!step ?x) (report))
    ((at ?x))
    ((!step ?x)))
  (:method (report)
    ((eval (shop2::print-current-plan)) (eval (shop2::print-current-tasks)))
    ())))
(defproblem p printing ((at home) (at work)) (:unordered (go home) (go work) (report) (report)))"""


def test_the_lisp_printers_see_the_node_being_expanded() -> None:
    lib = shop.read_library([_PRINTING], check=False)
    outputs = []
    for cls in (Planner, _ByGenerators):
        out = io.StringIO()
        result = cls(lib.domains["PRINTING"], lib.problems["P"], which="all", trace=out).run()
        outputs.append(([p.full_steps for p in result.plans], out.getvalue()))
    assert outputs[0] == outputs[1]
    assert "going to" in outputs[0][1] and "!STEP" in outputs[0][1]  # the printers did print


_SAMPLE = ("blocks", "logistic", "depots", "UMT2", "toy")


@pytest.mark.skipif(not available(), reason=SKIP_REASON)
@pytest.mark.parametrize("suite", _SAMPLE)
def test_the_example_suites_search_alike(suite: str) -> None:
    picked = [c for c in cases((suite,)) if c.status == "ok"][:4]
    assert picked
    for case in picked:
        domain = shop.read_domain(case.domain_file, check=False)
        problem = shop.read_problems(case.problem_file)[case.problem]
        ours, reference = _both(domain, problem, which="first", time_limit_s=120)
        assert ours == reference, case.id


_DUPLICATES = """(defdomain dups (
  (:operator (!visit ?x) () () ((seen ?x)))
  (:method (tour ?z)
    ((near ?z ?y ?w))
    (:unordered (!visit ?y) (!visit ?z)))
  (:method (tour ?z)
    ((near ?z ?y ?w))
    ((!visit ?y)))
  (:method (tour ?z)
    ((near ?z ?y ?w) (near ?z ?v ?w))
    ((!visit ?y) (!visit ?v) (!visit ?w)))))
(defproblem p dups ((near a b c) (near a b d) (near a c c) (near a 1 e) (near a 1.0 e))
  ((tour a)))"""


@pytest.mark.parametrize("cls", [Planner, _ByGenerators])
def test_reductions_are_made_once_each_as_by_the_general_path(cls: type[Planner]) -> None:
    # ?w is bound but not put in by the first two methods: their rows give equal
    # reductions, made once each; the third's rows differ in ?y, ?v or ?w, all put in
    # (1 and 1.0 are two values, as by EQUAL)
    lib = shop.read_library([_DUPLICATES], check=False)
    outcomes = [_outcome(cls(lib.domains["DUPS"], lib.problems["P"], which="all", fast_paths=fast))
                for fast in (True, False)]
    assert outcomes[0] == outcomes[1]
    plans = [steps for steps, *_rest in outcomes[0][0]]
    assert plans.count((("!VISIT", "B"), ("!VISIT", "A"))) == 1  # rows (b c) and (b d), one reduction
    assert plans.count((("!VISIT", "B"),)) == 1
    singles = [p[0][1] for p in plans if len(p) == 1]
    assert [type(x) for x in singles if x == 1] == [int, type(shop.parse_sexpr("1.0"))]
