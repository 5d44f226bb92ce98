"""The in-server planner's problem, built from the checked request, is the one the rendered text reads as.

``problem_of`` skips writing the ``defproblem`` text and reading it back
for requests of names only; here both are made from the same requests and
compared, and the forklift request is planned both ways to the same plan.
"""

from __future__ import annotations

import random

from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS, SHOP_DOMAINS

import shop
from workstation.backends.direct_problem import problem_of
from workstation.problem import make_plan_request, quoted, render_problem


def read_back(request: object) -> shop.Problem:
    assert hasattr(request, "problem")
    return shop.read_problems(render_problem(request))[request.problem.upper()]  # type: ignore[arg-type]


def test_the_forklift_request_is_the_problem_its_text_reads_as_and_plans_the_same() -> None:
    request = make_plan_request("forklift", "example", FORKLIFT_STATE, FORKLIFT_TASKS)
    built = problem_of(request)
    assert built is not None and built == read_back(request)
    domain = shop.read_domain(SHOP_DOMAINS / "forklift.lisp")
    plans = [shop.find_plans(domain, p, which="first").plans[0].steps for p in (built, read_back(request))]
    assert plans[0] == plans[1] and len(plans[0]) == 4


def test_random_requests_of_names_read_the_same() -> None:
    rng = random.Random(25)
    names = ["a", "Node-1", "x_2", "nil", "NIL", "t", "robot1", "Block9"]
    heads = ["at", "Free", "holding", "on-top"]
    for _ in range(300):
        state = [(rng.choice(heads), *rng.choices(names, k=rng.randint(0, 3))) for _ in range(rng.randint(0, 5))]
        tasks = [(rng.choice(["unload", "!move", "!!note", "Go"]), *rng.choices(names, k=rng.randint(0, 3)))
                 for _ in range(rng.randint(1, 3))]
        request = make_plan_request("forklift", rng.choice(["example", "P1"]), state, tasks)
        built = problem_of(request)
        assert built is not None
        assert built == read_back(request)


def test_anything_but_names_is_left_to_the_reader() -> None:
    for state, tasks in (([("at", 3)], FORKLIFT_TASKS), ([("at", "-2.5")], FORKLIFT_TASKS),
                         ([("at", ("a", "b"))], FORKLIFT_TASKS), (FORKLIFT_STATE, [(":ordered", ("a",), ("b",))]),
                         (FORKLIFT_STATE, [(":task", ":immediate", "a")])):
        assert problem_of(make_plan_request("forklift", "p", state, tasks)) is None
    request = make_plan_request("forklift", "p", FORKLIFT_STATE, FORKLIFT_TASKS)
    declared = type(request)(request.domain, request.problem, ((("at", quoted(("a", "b")))),), request.tasks,
                             structured=("argument 1 of state fact 1 (at ...)",))
    assert problem_of(declared) is None
