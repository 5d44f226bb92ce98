"""Bindings made while reducing one task reach every later task (issue 20).

The suites never reduce a compound task that holds a variable, so these
tiny domains do: bindings by method preconditions, operator preconditions,
``assign``, head unification, under ``:ordered``, ``:unordered`` and
``:immediate``, from the problem's own task list, and the printout of a
step that is still unground.  Expected plans come from the real SHOP2
(see ``shop_binding_cases``); where SBCL is installed they are checked
again, and generated networks are compared with it too.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shared_dirs import ORACLE, needs_oracle
from shop_binding_cases import ALL_PLANS, CASES, OPERATORS, domain_text, problem_text

import shop

_FRESH = re.compile(r"#:(\?[A-Z]+)\d+")


def _normal(steps: list[str]) -> list[str]:
    """Steps with the counter of SHOP2-made variables (``#:?Y189``) left out."""
    return [_FRESH.sub(r"#:\1", s) for s in steps]


def _ours(domain: str, problem: str, which: str = "first") -> list[list[str]] | str | None:
    """Our plans as SHOP2 prints their steps; "error" if planning stopped with one."""
    dom = shop.read_domain(domain)
    (prob,) = shop.read_problems(problem).values()
    try:
        result = shop.find_plans(dom, prob, which=which, time_limit_s=60)
    except shop.ShopError:
        return "error"
    assert not result.timed_out
    if not result.plans:
        return None
    for plan in result.plans:
        shop.validate_plan(dom, prob, plan)
    return [_normal([shop.format_term(s) for s in p.full_steps]) for p in result.plans]


def _first(outcome: list[list[str]] | str | None) -> list[str] | str | None:
    return outcome[0] if isinstance(outcome, list) else outcome


@pytest.mark.parametrize("name", sorted(CASES))
def test_binding_reaches_later_tasks_as_in_shop2(name: str) -> None:
    expected = CASES[name][3]
    want = _normal(expected) if isinstance(expected, list) else expected
    assert _first(_ours(domain_text(name), problem_text(name))) == want


@pytest.mark.parametrize("name", sorted(ALL_PLANS))
def test_every_plan_keeps_its_own_bindings(name: str) -> None:
    assert _ours(domain_text(name), problem_text(name), which="all") == ALL_PLANS[name]


ISSUE_EXAMPLE = """(defdomain carry (
  (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
  (:method (pick ?x) () ((!choose ?x)))
  (:method (use ?x) () ((!use ?x)))
  (:operator (!choose ?x) ((candidate ?x)) () ())
  (:operator (!use ?x) () () ((used ?x)))))
(defproblem p carry ((candidate box7)) ((fetch-and-use ?what)))
"""


def test_issue_example_through_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "carry.lisp"
    path.write_text(ISSUE_EXAMPLE)
    proc = subprocess.run([sys.executable, "-m", "shop", str(path), str(path), "p"],
                          capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, "(((!CHOOSE BOX7) (!USE BOX7)))\n", "")


def test_a_step_keeps_what_it_was_when_applied_but_the_tree_gets_every_binding() -> None:
    """SHOP2 prints a step as it was applied and substitutes the final
    bindings into the plan tree only (checked with FIND-PLANS :PLAN-TREE T:
    plan ``(!NOOP ?WHAT) (!CHOOSE BOX7) (!LOOK BOX7)``, tree root ``(TOP BOX7)``
    with first step ``(!NOOP BOX7)``)."""
    name = "step_before_binding"
    dom = shop.read_domain(domain_text(name))
    prob = shop.read_problems(problem_text(name))["P"]
    plan = shop.find_plans(dom, prob).plans[0]
    assert shop.format_plans_lisp([plan]) == "(((!NOOP ?WHAT) (!CHOOSE BOX7) (!LOOK BOX7)))"
    (root,) = plan.tree
    assert root.task == ("TOP", "BOX7")
    assert [c.step for c in root.children] == [("!NOOP", "BOX7"), ("!CHOOSE", "BOX7"), ("!LOOK", "BOX7")]


def test_a_variable_no_task_binds_prints_as_shop2s_made_symbol() -> None:
    name = "unground_step_at_end"
    dom = shop.read_domain(domain_text(name))
    plan = shop.find_plans(dom, shop.read_problems(problem_text(name))["P"]).plans[0]
    assert re.fullmatch(r"\(\(\(!NOOP \?WHAT\) \(!LOOK #:\?Y\d+\)\)\)", shop.format_plans_lisp([plan]))
    # read back (as the SBCL backends read SHOP2's printout), the made symbol is a variable
    assert shop.parse_sexpr(shop.format_term(plan.steps[1]))[1][:2] == "?Y"


def _oracle(domain: str, problem: str, tmp: Path) -> list[str] | str | None:
    path = tmp / "case.lisp"
    path.write_text(f"{domain}\n{problem}\n")
    proc = subprocess.run([str(ORACLE), "--full", "--timeout", "60", str(path), str(path), "P"],
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == 1:
        return None
    if proc.returncode == 2 and "SHOP2 ERROR" in proc.stderr:
        return "error"
    assert proc.returncode == 0, proc.stderr[-300:]
    return _normal(proc.stdout.splitlines())


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.sbcl
@needs_oracle
def test_recorded_binding_cases_agree_with_real_shop2(name: str, tmp_path: Path) -> None:
    expected = CASES[name][3]
    want = _normal(expected) if isinstance(expected, list) else expected
    assert _oracle(domain_text(name), problem_text(name), tmp_path) == want


# -- generated networks: an operator binds a variable that later tasks use -----------

_BOXES = ("box1", "box2", "box3")
# operators beyond the cases' own: one that binds by a test, one by assign
_MORE_OPERATORS = """
  (:operator (!check ?x) ((good ?x)) () ())
  (:operator (!set ?x) ((assign ?x 'box2)) () ())
"""


def _primitive(draw: st.DrawFn, variables: list[str]) -> str:
    op = draw(st.sampled_from(["!choose", "!check", "!set", "!noop", "!look", "!use"]))
    return f"({op} {draw(st.sampled_from(variables))})"


def _net(draw: st.DrawFn, tasks: list[str]) -> str:
    kind = draw(st.sampled_from([":ordered", ":unordered"]))
    return f"({kind} {' '.join(tasks)})"


@st.composite
def binding_problems(draw: st.DrawFn) -> str:
    """A domain and problem: SUB0 (one argument) and SUB1 (two) have one or
    two methods each, with preconditions that bind or test their arguments
    or a free variable; the problem's first task binds ?P, later ones use ?P
    and ?Q."""
    candidates = draw(st.lists(st.sampled_from(_BOXES), min_size=1, max_size=3, unique=True))
    good = draw(st.lists(st.sampled_from(_BOXES), max_size=3, unique=True))
    facts = [f"(candidate {b})" for b in candidates] + [f"(good {b})" for b in good]
    methods = []
    for _ in range(draw(st.integers(1, 2))):
        pre = draw(st.sampled_from(["()", "((candidate ?x))", "((good ?x))", "((candidate ?z))",
                                    "(:first (candidate ?x))"]))
        tasks = [_primitive(draw, ["?x", "?z"]) for _ in range(draw(st.integers(1, 2)))]
        methods.append(f"(:method (sub0 ?x) {pre} {_net(draw, tasks)})")
    for _ in range(draw(st.integers(1, 2))):
        pre = draw(st.sampled_from(["()", "((good ?y))", "((candidate ?x))"]))
        tasks = [draw(st.sampled_from([_primitive(draw, ["?x", "?y", "?z"]),
                                       f"(sub0 {draw(st.sampled_from(['?x', '?y', '?z']))})"]))
                 for _ in range(draw(st.integers(1, 3)))]
        methods.append(f"(:method (sub1 ?x ?y) {pre} {_net(draw, tasks)})")
    first = draw(st.sampled_from(["(!choose ?p)", "(sub0 ?p)", "(sub1 ?p ?q)", "(!set ?p)"]))
    later = [draw(st.sampled_from([_primitive(draw, ["?p", "?q"]), "(sub0 ?p)", "(sub1 ?q ?p)"]))
             for _ in range(draw(st.integers(1, 2)))]
    domain = f"(defdomain d ({OPERATORS}{_MORE_OPERATORS}\n  " + "\n  ".join(methods) + "))"
    return f"{domain}\n(defproblem p d ({' '.join(facts)}) {_net(draw, [first, *later])})"


@pytest.mark.sbcl
@needs_oracle
@settings(max_examples=25, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=binding_problems())
def test_generated_networks_bind_as_shop2_does(text: str, tmp_path: Path) -> None:
    domain, problem = text.split("\n(defproblem")
    problem = "(defproblem" + problem
    assert _first(_ours(domain, problem)) == _oracle(domain, problem, tmp_path), text
