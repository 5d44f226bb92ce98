"""The data rule of the registry: atoms unless a domain declares structure, and declared lists quoted.

The end-to-end tests (real sockets, every backend, forms that would start a
program) are in tests/integration/test_security_data.py; these pin the rule's
edges: how a declaration is read, which argument it opens, and what the
problem file then holds.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from workstation.errors import RequestError
from workstation.problem import make_plan_request, render_problem
from workstation.registry import DomainRegistry, structure_in
from workstation.shop2_output import read_forms

DOMAIN = """;;; A route planner.
;;; structured-arguments: (route 2) (follow 1 2)
(defdomain routes (
  (:operator (!go ?r ?path) ((route ?r ?path)) () ((gone ?r)))
  (:method (follow ?r ?path) () ((!go ?r ?path)))
  (:method (wait ?r ?n) ((assign ?m (call + ?n 1))) ((!go ?r ?m)))))
"""


@pytest.fixture
def registry(tmp_path: Path) -> DomainRegistry:
    (tmp_path / "routes.lisp").write_text(DOMAIN, encoding="utf-8")
    return DomainRegistry(tmp_path)


def test_a_declaration_is_read_from_its_comment(tmp_path: Path) -> None:
    path = tmp_path / "d.lisp"
    path.write_text(DOMAIN, encoding="utf-8")
    assert structure_in(path) == {"route": frozenset({2}), "follow": frozenset({1, 2})}


@pytest.mark.parametrize("line", [";;; structured-arguments: route 2", ";;; structured-arguments: (route two)",
                                  ";;; structured-arguments:", ";;; structured-arguments: (route 2) (eval"])
def test_a_declaration_that_does_not_parse_opens_nothing(tmp_path: Path, line: str) -> None:
    path = tmp_path / "d.lisp"
    path.write_text(line + "\n(defdomain d ((:operator (!a ?x) () () ())))\n", encoding="utf-8")
    assert structure_in(path) == {}


def test_a_declared_list_is_written_quoted(registry: DomainRegistry) -> None:
    entry = registry.lookup("routes")
    request = entry.admit(make_plan_request("routes", "p", [("route", "r1", ("n1", "n2"))],
                                            [("follow", "r1", ("n1", ("n2", 3)))]))
    (form,) = read_forms(render_problem(request))
    assert form[3] == (("route", "r1", ("quote", ("n1", "n2"))),)
    assert form[4] == (("follow", "r1", ("quote", ("n1", ("n2", 3)))),)
    assert request.structured == ("argument 2 of state fact 1 (route r1 (n1 n2))",
                                  "argument 2 of task 1 (follow r1 (n1 (n2 3)))")
    assert "never as Lisp: argument 2 of state fact 1 (route r1 (n1 n2))" in request.data_note()


def test_atoms_pass_unchanged_and_leave_no_note(registry: DomainRegistry) -> None:
    request = make_plan_request("routes", "p", [("route", "r1", "n1")], [("wait", "r1", 4)])
    admitted = registry.lookup("routes").admit(request)
    assert admitted == request and admitted.data_note() == ""


@pytest.mark.parametrize("state, tasks, words", [
    ([("route", ("r1",), "n1")], [("wait", "r1", 1)],
     "expected argument 1 of state fact 1 (route (r1) n1) to be a symbol or a number, found the list (r1): "
     "domain routes declares only argument 2 of route as structured"),
    ([("at", "r1", ("car", ("quote", "abc")))], [("wait", "r1", 1)],
     "argument 2 of state fact 1 (at r1 (car (quote abc))) to be a symbol or a number, found the list "
     "(car (quote abc)): domain routes declares no structured argument of at"),
    ([], [(":ordered", ("wait", "r1", ("call", "f")))],
     "argument 2 of task 1 (wait r1 (call f)) to be a symbol or a number"),
    ([], [(":task", ":immediate", "wait", "r1", ("x",))], "argument 2 of task 1 (wait r1 (x))"),
])
def test_a_list_where_nothing_is_declared_is_refused_naming_where(registry: DomainRegistry, state: list,
                                                                  tasks: list, words: str) -> None:
    with pytest.raises(RequestError) as caught:
        registry.lookup("routes").admit(make_plan_request("routes", "p", state, tasks))
    assert words in str(caught.value)


def test_an_undefined_task_is_refused_before_its_data_is_looked_at(registry: DomainRegistry) -> None:
    with pytest.raises(RequestError, match="expected task 1 to be a task domain routes defines"):
        registry.lookup("routes").admit(make_plan_request("routes", "p", [], [("fly", ("up",))]))


def test_the_shipped_domains_declare_nothing() -> None:
    registry = DomainRegistry()
    assert all(registry.lookup(name).structure == {} for name in registry.names())


PATTERNS = """;;; pattern-arguments: (plan-goals 1)
(defdomain goals (
  (:operator (!do ?g) () () ((done ?g)))
  (:method (plan-goals (?goal . ?rest)) () ((!do ?goal) (plan-goals ?rest)))
  (:method (plan-goals nil) () ())))
"""


@pytest.fixture
def goals(tmp_path: Path) -> DomainRegistry:
    (tmp_path / "goals.lisp").write_text(PATTERNS, encoding="utf-8")
    return DomainRegistry(tmp_path)


def test_a_pattern_list_is_written_as_sent(goals: DomainRegistry) -> None:
    request = goals.lookup("goals").admit(make_plan_request("goals", "p", [], [("plan-goals", (("on", "a", "b"),))]))
    (form,) = read_forms(render_problem(request))
    assert form[4] == (("plan-goals", (("on", "a", "b"),)),)
    assert request.structured == ()


@pytest.mark.parametrize("head", ["funcall", "FUNCALL", "quote", "let", "eval", "call", "progn", "car", "setf"])
def test_a_pattern_list_may_not_start_with_a_lisp_operator_at_any_depth(goals: DomainRegistry, head: str) -> None:
    inner = (head, "x")
    with pytest.raises(RequestError, match=f"which starts with {head}, a Lisp operator"):
        goals.lookup("goals").admit(make_plan_request("goals", "p", [], [("plan-goals", (("on", "a", inner),))]))
