"""A method whose task list is one task with a rest variable, ``(method . ?args)`` (issue 28, item 2).

``data/meta/meta.lisp`` hands a compound task, an operator, an ``:immediate``
task and a second branch their arguments through a dotted rest, with no
argument, one, two and three. The recorded plans (``meta.P.plan``) are the
real SHOP2's, re-asked from the oracle where SBCL is installed; our planner
must give them through ``python -m shop``'s defaults and through the
workstation's embedded backend over a real socket. Problem ``p3`` passes
``pair`` one argument where it takes two: SHOP2 stops with its arity error,
and so does our planner.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_dirs import needs_oracle
from shop_recorded import embedded_plan, oracle_run, recorded_steps, shop_cli

DATA = Path(__file__).resolve().parent / "data" / "meta"
DOMAIN = DATA / "meta.lisp"
PROBLEMS = {"p1": [("top",)], "p2": [("metamethod", 1, 2)]}


def recorded(problem: str) -> str:
    return (DATA / f"meta.{problem}.plan").read_text(encoding="utf-8")


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_python_m_shop_gives_shop2s_plan(problem: str) -> None:
    done = shop_cli(DOMAIN, DOMAIN, problem)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # read without a finding
    assert done.stdout == recorded(problem)


def test_a_rest_of_the_wrong_arity_is_shop2s_arity_error() -> None:
    done = shop_cli(DOMAIN, DOMAIN, "p3")
    assert done.returncode == 2
    assert "arity mismatch: task (PAIR 1) has 1 arguments, method (PAIR ?A ?B) takes 2" in done.stderr


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_embedded_backend_gives_shop2s_plan(problem: str, tmp_path: Path) -> None:
    steps = embedded_plan(DOMAIN, tmp_path, PROBLEMS[problem])
    assert steps == recorded_steps(recorded(problem))


@needs_oracle
@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_recorded_plans_are_shop2s(problem: str) -> None:
    done = oracle_run(DOMAIN, DOMAIN, problem)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)
