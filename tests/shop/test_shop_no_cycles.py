"""A finished planning run leaves no reference cycle behind.

A run's planner holds its state (a copy of the problem's indexed facts,
hundreds of dicts for a small problem), its trail and its caches.  When
nothing holds the planner after ``find_plans`` returns, reference counting
must free all of it at once: a cycle through the planner (the domain's Lisp
view holding the planner's own methods made one) leaves it to the cyclic
collector, whose young generation then fills with one run's garbage per
call, and the collections it triggers cost more than the small run itself
(issue 25).  The check: with ``DEBUG_SAVEALL``, a collection after the run
finds none of the run's objects unreachable.
"""

from __future__ import annotations

import gc
import io
from collections.abc import Iterator

import pytest
from shop_suites import EXAMPLES, SKIP_REASON, available

import shop

_RUN_TYPES = {"Planner", "Prover", "State", "Evaluation", "PlannerView", "_Expanding", "_Node", "_Cursor"}
_PLANNER_TYPES = {"Planner", "Prover", "Evaluation", "_Node", "_Cursor"}
"""The run's own objects; the domain's Lisp, once it runs, keeps cycles of its own (closures
and the interpreter), which hold the view and the state but not the planner."""

_PRINTING = """(defdomain printing (
  (:operator (!step ?x) ((at ?x)) ((at ?x)) ((done ?x)))
  (:method (go ?x)
    ((eval (progn (format t "going to ~a~%" '?x) t)))
    ((report) (!step ?x) (report))
    ((at ?x))
    ((!step ?x)))
  (:method (report)
    ((eval (shop2::print-current-plan)) (eval (shop2::print-current-tasks)))
    ())))
(defproblem p printing ((at home) (at work)) (:unordered (go home) (go work) (report) (report)))"""


@pytest.fixture
def saved_garbage() -> Iterator[list[object]]:
    """gc.garbage with every unreachable object the next collection finds kept in it."""
    gc.collect()
    gc.set_debug(gc.DEBUG_SAVEALL)
    try:
        yield gc.garbage
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
        gc.collect()


def _run_objects(garbage: list[object], kinds: set[str] = _RUN_TYPES) -> list[str]:
    return sorted({type(o).__name__ for o in garbage} & kinds)


def test_a_run_whose_lisp_prints_the_plan_and_tasks_leaves_the_planner_in_no_cycle(saved_garbage: list[object]) -> None:
    lib = shop.read_library([_PRINTING], check=False)
    out = io.StringIO()
    result = shop.find_plans(lib.domains["PRINTING"], lib.problems["P"], which="all", trace=out)
    assert result.plans and "!STEP" in out.getvalue()  # the printers did read the run
    gc.collect()
    assert _run_objects(saved_garbage, _PLANNER_TYPES) == []


@pytest.mark.skipif(not available(), reason=SKIP_REASON)
@pytest.mark.parametrize("plan_tree", [False, True])
def test_a_blocks_run_leaves_no_cycle(saved_garbage: list[object], plan_tree: bool) -> None:
    domain = shop.read_domain(EXAMPLES / "blocks" / "block2.lisp", check=False)
    problem = shop.read_problems(EXAMPLES / "blocks" / "problem100.lisp")["BW_RAN_100_1"]
    gc.collect()
    saved_garbage.clear()
    result = shop.find_plans(domain, problem, plan_tree=plan_tree)
    assert result.plans
    del result
    gc.collect()
    assert _run_objects(saved_garbage) == []

