"""The planner's problem built straight from a checked request, without writing and reading it back.

The in-server planner used to read the ``defproblem`` text the pipeline had
rendered, which costs more than rendering it. For the usual request (flat
facts and tasks of names only, no declared lists) what the reader makes of
that text is simple: every name upper case, ``NIL`` the empty list, and the
task list normalised as SHOP2 does. :func:`problem_of` builds exactly that;
anything else (numbers, nested lists, keywords, quoted data) returns None
and is read from the text as before. ``tests/workstation/test_workstation_direct_problem.py``
checks that both give the same problem.
"""

from __future__ import annotations

import shop
from shop.model import process_task_list
from shop.terms import Atom
from shop.terms import Term as ShopTerm
from workstation.problem import PlanRequest, Term

__all__ = ["problem_of"]

#: What the reader's ``Problem.source`` says for a problem read from text.
_SOURCE = "<string>"


def _atoms(terms: tuple[Term, ...]) -> tuple[Atom, ...] | None:
    out = []
    for term in terms:
        if type(term) is not tuple or not term:
            return None
        atom: list[ShopTerm] = []
        for name in term:
            # Names only: a letter first (an argument), or SHOP2's ! of a task head at the front.
            if type(name) is not str or not (name[:1].isalpha() or (name[:1] == "!" and not atom)):
                return None
            upper = name.upper()
            atom.append(() if upper == "NIL" else upper)
        out.append(tuple(atom))
    return tuple(out)


def problem_of(request: PlanRequest) -> shop.Problem | None:
    """The problem :func:`shop.read_problems` would read from ``render_problem(request)``, or None if not simple."""
    if request.structured:
        return None
    state, tasks = _atoms(request.state), _atoms(request.tasks)
    if state is None or tasks is None:
        return None
    return shop.Problem(request.problem.upper(), request.domain.upper(), state, process_task_list(tasks), _SOURCE)
