"""The SHOP2 language feature by feature, on tiny hand-built domains."""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import pytest
from shared_dirs import ORACLE, needs_oracle
from shop_feature_cases import CASES

import shop
from shop import format_term


def plan_of(domain: str, problem: str, **kw: object) -> list[str] | None:
    dom = shop.read_domain(domain)
    prob = shop.read_problems(problem)["P"]
    result = shop.find_plans(dom, prob, **kw)  # type: ignore[arg-type]
    if not result.plans:
        return None
    plan = result.plans[0]
    shop.validate_plan(dom, prob, plan.full_steps)
    return [format_term(s) for s in plan.full_steps]


@pytest.mark.parametrize("name", sorted(CASES))
def test_feature_plan(name: str) -> None:
    domain, problem, expected = CASES[name]
    assert plan_of(domain, problem) == expected


@pytest.mark.sbcl
@needs_oracle
def test_feature_plans_agree_with_real_shop2(tmp_path: Path) -> None:
    for name, (domain, problem, expected) in CASES.items():
        d = tmp_path / f"{name}-d.lisp"
        p = tmp_path / f"{name}-p.lisp"
        d.write_text(domain)
        p.write_text(problem)
        proc = subprocess.run([str(ORACLE), "--full", "--timeout", "60", str(d), str(p), "P"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, (name, proc.stderr[-300:])
        assert proc.stdout.split("\n")[:-1] == expected, name


def test_internal_operators_are_hidden_from_short_steps() -> None:
    domain, problem, _ = CASES["internal_operators"]
    plan = shop.find_plans(shop.read_domain(domain), shop.read_problems(problem)["P"]).plans[0]
    assert plan.steps == (("!GO", "HERE"),)
    assert plan.full_steps[0] == ("!!NOTE", "HERE")
    assert plan.costs == (0, shop.SingleFloat(1.0))
    assert shop.format_plans_lisp([plan]) == "(((!GO HERE)))"
    assert shop.format_plans_lisp([]) == "NIL"
    assert shop.format_plans_lisp([plan], with_costs=True) == "(((!!NOTE HERE) 0 (!GO HERE) 1.0))"


COSTS = CASES["costs_and_alternatives"]


def test_which_all_returns_every_plan_in_order() -> None:
    dom, prob = shop.read_domain(COSTS[0]), shop.read_problems(COSTS[1])["P"]
    res = shop.find_plans(dom, prob, which="all")
    assert [p.steps for p in res.plans] == [(("!EXPENSIVE",),), (("!CHEAP",), ("!CHEAP",))]
    assert [p.cost for p in res.plans] == [10.0, 2.0]


def test_optimize_cost_finds_the_cheapest_plan() -> None:
    dom, prob = shop.read_domain(COSTS[0]), shop.read_problems(COSTS[1])["P"]
    res = shop.find_plans(dom, prob, optimize_cost=True)
    assert [p.steps for p in res.plans] == [(("!CHEAP",), ("!CHEAP",))]
    assert shop.find_plans(dom, prob, optimize_cost=5).plans[0].cost == 2.0
    assert shop.find_plans(dom, prob, optimize_cost=0.5).plans == []


def test_shallowest_and_all_shallowest() -> None:
    dom, prob = shop.read_domain(COSTS[0]), shop.read_problems(COSTS[1])["P"]
    assert [p.steps for p in shop.find_plans(dom, prob, which="shallowest").plans] == [(("!EXPENSIVE",),)]
    assert [p.steps for p in shop.find_plans(dom, prob, which="all-shallowest").plans] == [(("!EXPENSIVE",),)]


LOOP = """(defdomain d ((:operator (!tick) () () ()) (:method (forever) () ((!tick) (forever)))))"""


def test_time_limit_stops_an_endless_search() -> None:
    dom, prob = shop.read_domain(LOOP), shop.read_problems("(defproblem p d () ((forever)))")["P"]
    t0 = time.monotonic()
    res = shop.find_plans(dom, prob, time_limit_s=0.3)
    assert res.timed_out and res.plans == []
    assert time.monotonic() - t0 < 5


def test_cancel_event_stops_a_search_in_another_thread() -> None:
    dom, prob = shop.read_domain(LOOP), shop.read_problems("(defproblem p d () ((forever)))")["P"]
    cancel = threading.Event()
    box: list[shop.PlanResult] = []
    worker = threading.Thread(target=lambda: box.append(shop.find_plans(dom, prob, cancel=cancel)))
    worker.start()
    time.sleep(0.2)
    cancel.set()
    worker.join(10)
    assert not worker.is_alive() and box[0].timed_out


def test_ten_thousand_step_plan_needs_no_recursion() -> None:
    dom = shop.read_domain("""(defdomain count (
      (:operator (!dec ?n ?m) ((n ?n) (assign ?m (- ?n 1))) ((n ?n)) ((n ?m)))
      (:method (down) ((n ?n) (call > ?n 0)) ((!dec ?n ?m) (down)) () ())))""")
    prob = shop.read_problems("(defproblem p count ((n 10000)) ((down)))")["P"]
    plan = shop.find_plans(dom, prob, plan_tree=False).plans[0]
    assert len(plan.steps) == 10000
    assert plan.steps[-1] == ("!DEC", 1, 0)


def test_unknown_function_is_named_and_user_functions_can_be_registered() -> None:
    text = "(defdomain d ((:operator (!use ?x) () () ()) (:method (m) ((assign ?y (triple 3))) ((!use ?y)))))"
    dom = shop.read_domain(text)
    prob = shop.read_problems("(defproblem p d () ((m)))")["P"]
    with pytest.raises(shop.ShopEvalError, match="TRIPLE"):
        shop.find_plans(dom, prob)
    dom.register_function("triple", lambda x: 3 * x)
    assert shop.find_plans(dom, prob).plans[0].steps == (("!USE", 9),)


def test_registered_functions_belong_to_the_domains_they_were_registered_in() -> None:
    # no process-wide registry: a function registered for two domains is not seen by a third
    text = "(defdomain d ((:operator (!use ?x) () () ()) (:method (m) ((assign ?y (triple 3))) ((!use ?y)))))"
    first, second, other = (shop.read_domain(text) for _ in range(3))
    prob = shop.read_problems("(defproblem p d () ((m)))")["P"]
    shop.register_function("triple", lambda x: 3 * x, first, second)
    assert shop.find_plans(first, prob).plans[0].steps == (("!USE", 9),)
    assert shop.find_plans(second, prob).plans[0].steps == (("!USE", 9),)
    with pytest.raises(shop.ShopEvalError, match="TRIPLE"):
        shop.find_plans(other, prob)
    with pytest.raises(shop.ShopUsageError, match="expected the domains to register TRIPLE in"):
        shop.register_function("triple", lambda x: 3 * x)


def test_symbols_are_never_evaluated_as_python() -> None:
    text = "(defdomain d ((:operator (!use ?x) () () ()) (:method (m) ((assign ?y (__import__ \"os\"))) ((!use ?y)))))"
    dom = shop.read_domain(text)
    with pytest.raises(shop.ShopEvalError, match="__IMPORT__"):
        shop.find_plans(dom, shop.read_problems("(defproblem p d () ((m)))")["P"])


def test_arity_mismatch_while_planning_is_an_error_like_shop2() -> None:
    dom = shop.read_domain("(defdomain d ((:operator (!a ?x) () () ())))")
    prob = shop.read_problems("(defproblem p d () ((!a 1 2)))")["P"]
    with pytest.raises(shop.PlanningError, match="arity"):
        shop.find_plans(dom, prob)


def test_no_plan_is_a_normal_result() -> None:
    dom = shop.read_domain("(defdomain d ((:operator (!a) ((never)) () ())))")
    res = shop.find_plans(dom, shop.read_problems("(defproblem p d () ((!a)))")["P"])
    assert res.plans == [] and not res and not res.timed_out


def test_validate_plan_reports_the_failing_step() -> None:
    dom = shop.read_domain(shop.domain_path("forklift"))
    prob = shop.read_problems(shop.domain_path("forklift-example"))["EXAMPLE"]
    bad = [("!MOVE", "ROBOT1", "NODE1", "NODE6"), ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11")]
    with pytest.raises(shop.PlanValidationError) as info:
        shop.validate_plan(dom, prob, bad)
    assert info.value.index == 1 and info.value.step == bad[1]
    with pytest.raises(shop.PlanValidationError, match="no operator"):
        shop.validate_plan(dom, prob, [("!FLY", "ROBOT1")])


def test_problem_sets_and_make_problem_forms_are_recognised() -> None:
    lib = shop.read_library([
        "(in-package :shop2-user) (defun f () (defdomain (dd :redefine-ok t) ((:operator (!a) () () ()))))"
        " (eval-when (:load-toplevel) (f))",
        "(make-problem 'p1 'dd '() '((!a))) (defproblem p2 () ((!a))) (def-problem-set s (p1 p2))",
    ])
    assert list(lib.domains) == ["DD"]
    assert list(lib.problems) == ["P1", "P2"]
    assert lib.problem_sets == {"S": ["P1", "P2"]}
    assert lib.problems["P1"].domain_name == "DD"
