"""The usual request's one-walk check gives what the general check gives, and refuses what it refuses.

``plan_request_of`` checks a flat, symbols-only request in one walk over
the decoded CLAMR values (names remembered once passed); every other
request takes ``make_plan_request``. Both are run here on the same decoded
requests: the same :class:`PlanRequest`, or the same error and message.
"""

from __future__ import annotations

import random
from typing import Any

import pytest

import clamr
from workstation.errors import RequestError
from workstation.problem import Limits, make_plan_request
from workstation.wire import _flat_request, plan_request_of, to_request_value


def decoded(**params: Any) -> clamr.Message:
    params.setdefault("domain", "forklift")
    message = clamr.decode(clamr.encode(clamr.request_plan(id="r1-1", sender="robot1", **params)))
    assert isinstance(message, clamr.Message)
    return message


DEFAULT = Limits()


def general(params: Any, limits: Limits = DEFAULT) -> Any:
    return make_plan_request(
        to_request_value(params.get("domain")) if params.get("domain") is not None else None,
        to_request_value(params.get("problem")) if params.get("problem") is not None else None,
        to_request_value(params.get("state", ())), to_request_value(params.get("tasks", ())), limits)


def outcome(check: Any, params: Any, limits: Limits = DEFAULT) -> tuple[str, object]:
    try:
        return "ok", check(params, limits)
    except RequestError as exc:
        return type(exc).__name__, str(exc)


FLAT = dict(problem="example", state=[("free", "node11"), ("at", "robot1", "node1"), ("holding", "robot1", "nil")],
            tasks=[("unload", "robot1", "block1", "node11"), ("!move", "robot1", "node1", "node6")])


def test_the_usual_request_takes_the_one_walk_and_gives_the_general_request() -> None:
    params = decoded(**FLAT).params
    assert _flat_request(params, Limits()) is not None  # the fast path, not the fallback
    assert plan_request_of(params) == general(params)
    no_problem = clamr.decode(b"(REQUEST :sender robot1 :id r1-2 :action PLAN :params (:domain forklift "
                              b":state ((at robot1 node1)) :tasks ((unload robot1 block1 node11))))\n")
    assert isinstance(no_problem, clamr.Message)
    assert _flat_request(no_problem.params, Limits()) is not None
    assert plan_request_of(no_problem.params) == general(no_problem.params)
    assert plan_request_of(no_problem.params).problem == "problem"


@pytest.mark.parametrize("params", [
    dict(FLAT, state=[("nil", "a")]),                      # a Lisp constant as a predicate
    dict(FLAT, tasks=[("t", "a")]),                        # ... as a task
    dict(FLAT, domain="nil"),                              # ... as the domain
    dict(FLAT, state=[("at", "?x", "node1")]),             # a variable in the data
    dict(FLAT, state=[("at", "+", "node1")]),              # an operator symbol
    dict(FLAT, state=[("!at", "robot1")]),                 # a task name's ! on a predicate
    dict(FLAT, state=[("at", 3, "node1")]),                # a number: the general path
    dict(FLAT, state=[("at", ("a", "b"))]),                # a nested list
    dict(FLAT, state=[("at", clamr.Text("robot1"))]),      # a string
    dict(FLAT, tasks=[(clamr.Keyword("ordered"), ("a",), ("b",))]),
    dict(FLAT, tasks=[]),
    dict(FLAT, state=[()]),
    dict(FLAT, problem="t"),
])
def test_anything_else_gets_the_general_answer(params: dict[str, Any]) -> None:
    message = decoded(**params)
    assert outcome(lambda p, _: plan_request_of(p), message.params) == outcome(general, message.params)


def test_a_limit_reached_is_the_general_paths_refusal() -> None:
    params = decoded(**FLAT).params
    for limits in (Limits(max_facts=2), Limits(max_tasks=1), Limits(max_atoms=10)):
        assert outcome(plan_request_of, params, limits) == outcome(general, params, limits)
        assert outcome(plan_request_of, params, limits)[0] == "LimitError"


def test_random_requests_agree() -> None:
    rng = random.Random(25)
    names = ["a", "B", "node-1", "x_2", "nil", "T", "?v", "!m", "!!n", "-", "robot1"]
    for _ in range(500):
        def atom() -> Any:
            return rng.choice(names + [7, -1, 2.5, ("a", "b")])
        state = [tuple(rng.choice(names) if i == 0 else atom() for i in range(rng.randint(1, 4)))
                 for _ in range(rng.randint(0, 4))]
        tasks = [tuple(rng.choice(names) if i == 0 else atom() for i in range(rng.randint(1, 3)))
                 for _ in range(rng.randint(0, 3))]
        params = decoded(problem=rng.choice(names), state=state, tasks=tasks).params
        assert outcome(lambda p, _: plan_request_of(p), params) == outcome(general, params)
