"""SHOP2's exported helpers (``variablep``, ``groundp`` ...) in a domain's Lisp (issue 28, item 1).

``data/shop_api/api.lisp`` calls each helper from ``assign`` and from its
own ``defun`` forms and records what it got in the plan's steps, so the plan
is the helpers' answers. The recorded plans (``api.P.plan``) are the real
SHOP2's, re-asked from the oracle where SBCL is installed; our planner must
give them through ``python -m shop``'s defaults and through the workstation's
embedded backend over a real socket.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_dirs import needs_oracle
from shop_recorded import embedded_plan, oracle_run, recorded_steps, shop_cli

DATA = Path(__file__).resolve().parent / "data" / "shop_api"
DOMAIN = DATA / "api.lisp"
PROBLEMS = {"p1": "top", "p2": "top2"}


def recorded(problem: str) -> str:
    return (DATA / f"api.{problem}.plan").read_text(encoding="utf-8")


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_python_m_shop_gives_shop2s_answers(problem: str) -> None:
    done = shop_cli(DOMAIN, DOMAIN, problem)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_embedded_backend_gives_shop2s_answers(problem: str, tmp_path: Path) -> None:
    steps = embedded_plan(DOMAIN, tmp_path, [(PROBLEMS[problem],)])
    assert steps == recorded_steps(recorded(problem))


@needs_oracle
@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_recorded_answers_are_shop2s(problem: str) -> None:
    done = oracle_run(DOMAIN, DOMAIN, problem)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)
