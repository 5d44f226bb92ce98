"""What ``python -m shop`` says when there is nothing to show: no plan tree, a problem for another domain.

The real command as a child process, on the shipped forklift domain.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DOMAINS = Path(__file__).resolve().parents[2] / "shop" / "domains"
FORKLIFT = DOMAINS / "forklift.lisp"


def shop(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shop", *args], capture_output=True, text=True, timeout=120,
                          check=False, cwd=cwd)


@pytest.fixture
def no_plan(tmp_path: Path) -> Path:
    path = tmp_path / "no-plan.lisp"
    path.write_text("(defproblem np forklift ((at robot1 node1)) ((unload robot1 block9 node11)))\n")
    return path


def test_tree_format_dot_with_no_plan_draws_a_graph_that_says_so(no_plan: Path) -> None:
    done = shop(str(FORKLIFT), str(no_plan), "--tree-format", "dot", cwd=no_plan.parent)
    assert done.returncode == 1
    assert done.stdout == 'digraph "NP" {\n  label="no plan found for problem NP, so no plan tree"; labelloc=t;\n}\n'
    assert done.stderr == "no plan found for problem NP\n"


def test_tree_format_text_with_no_plan_says_there_is_no_tree(no_plan: Path) -> None:
    done = shop(str(FORKLIFT), str(no_plan), "--tree-format", "text", cwd=no_plan.parent)
    assert done.returncode == 1
    assert done.stdout == "no plan found for problem NP, so no plan tree\n"


def test_a_problem_for_another_domain_names_the_loaded_domain_and_its_tasks(tmp_path: Path) -> None:
    problem = tmp_path / "blocks-problem.lisp"
    problem.write_text("(defproblem bp blocks ((on a b) (clear a)) ((stack a c)))\n")
    done = shop(str(FORKLIFT), str(problem), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr == (
        f"error: problem BP (the problem names the domain BLOCKS) asks for STACK, which the domain FORKLIFT loaded "
        f"from {FORKLIFT} does not define; it defines the tasks UNLOAD, LOAD, GOTO and the operators !MOVE, "
        f"!PICKUP, !PUTDOWN\n")
