"""SHOP2's exported helpers that a domain's Lisp calls: variables, terms and plans.

Domain files written for SHOP2 call some of the functions its package
exports from ``call``, ``eval``, ``assign`` and their own ``defun`` forms: is
this a SHOP variable, is this term ground, which variables does it hold,
which steps of a plan are internal operators. Each behaves as SHOP2 2.11's
does on the values a domain can hand it (docs/shop-lisp.md, "SHOP2's
helpers"). None is standard Common Lisp (so no package lock guards the name;
a domain that redefines one breaks SHOP2 itself, which calls them).

Where this differs from SHOP2 it says so: SHOP2's ``variablep`` asks a
property its domain reader put on each symbol it met as a variable; here a
variable is what our reader takes for one, a symbol whose name starts with
``?``. The two agree on every symbol a domain or problem writes as a
variable.
"""

from __future__ import annotations

from typing import Any

from ..errors import LispRuntimeError
from ..fuel import POLL_MASK, poll
from ..runtime import Runtime
from ..values import NIL, Cons, T, is_number, lisp_list
from .common import keywords, test_of, truthy, type_error
from .equality import eql
from .registry import builtin

__all__ = ["variablep", "groundp", "extract_variables", "internal_operator_p"]


def _is_variable(x: Any) -> bool:
    return type(x) is str and len(x) > 1 and x[0] == "?"


@builtin("VARIABLEP", standard=False)
def variablep(x: Any) -> Any:
    """T for a SHOP variable (a symbol ``?name``), else NIL."""
    return T if _is_variable(x) else NIL


@builtin("GROUNDP", standard=False)
def groundp(x: Any) -> Any:
    """T if no SHOP variable occurs anywhere in X (car and cdr of every cons, as SHOP2 walks it)."""
    stack = [x]
    n = 0
    while stack:
        n += 1
        if not n & POLL_MASK:
            poll()
        y = stack.pop()
        if type(y) is Cons:
            stack.append(y.cdr)
            stack.append(y.car)
        elif _is_variable(y):
            return NIL
    return T


def _union(first: list[Any], second: list[Any], same: Any) -> list[Any]:
    """SHOP2's ``shop-union``: FIRST, then the elements of SECOND not in FIRST (by SAME), in order."""
    return first + [e for e in second if not any(same(e, f) for f in first)]


def _variables(x: Any, depth: int = 0) -> list[Any]:
    if _is_variable(x):
        return [x]
    if type(x) is not Cons or x.car == "FORALL":
        return []
    if depth > 10000:
        raise LispRuntimeError("extract-variables: expected a term, found one nested more than 10000 deep")
    poll()
    return _union(_variables(x.car, depth + 1), _variables(x.cdr, depth + 1), eql)


@builtin("EXTRACT-VARIABLES", rt=True, standard=False)
def extract_variables(rt: Runtime, x: Any) -> Any:
    """The SHOP variables of X, each once, in SHOP2's order (a ``forall`` form's own are left out)."""
    found = _variables(x)
    rt.charge_cells(len(found))
    return lisp_list(found)


def _proper(x: Any, who: str) -> list[Any]:
    out: list[Any] = []
    while type(x) is Cons:
        out.append(x.car)
        x = x.cdr
        if not len(out) & POLL_MASK:
            poll()
    if x != () or type(x) is not tuple:
        raise type_error(who, "a proper list", x)
    return out


@builtin("SHOP-UNION", rt=True, standard=False)
def shop_union(rt: Runtime, first: Any, second: Any, *options: Any) -> Any:
    """SHOP2's platform-independent union: FIRST, then what SECOND adds, in order (``:test``, default eql)."""
    opts = keywords(options, (":TEST",), "shop-union")
    same = test_of(rt, opts, "shop-union")
    items = _union(_proper(first, "shop-union"), _proper(second, "shop-union"), same)
    rt.charge_cells(len(items))
    return lisp_list(items)


@builtin("INTERNAL-OPERATOR-P", standard=False)
def internal_operator_p(name: Any) -> Any:
    """T for the name of an internal operator (``!!name``), which SHOP2 leaves out of a printed plan."""
    return T if type(name) is str and name.startswith("!!") else NIL


def _step_name(step: Any) -> Any:
    return step.car if type(step) is Cons else step


@builtin("REMOVE-COSTS", rt=True, standard=False)
def remove_costs(rt: Runtime, plan: Any) -> Any:
    """A plan as SHOP2 returns it (step, cost, step, cost ...) without its costs."""
    items = _proper(plan, "remove-costs")
    if len(items) % 2:
        raise LispRuntimeError(f"remove-costs: expected steps each followed by a cost, found {len(items)} elements")
    for cost in items[1::2]:
        if not is_number(cost):
            raise type_error("remove-costs", "a number (a step's cost)", cost)
    steps = items[0::2]
    rt.charge_cells(len(steps))
    return lisp_list(steps)


@builtin("SHORTER-PLAN", rt=True, standard=False)
def shorter_plan(rt: Runtime, plan: Any) -> Any:
    """A plan with costs (step, cost ...) as its steps only, internal operators left out."""
    items = _proper(plan, "shorter-plan")
    steps = [s for s in items[0::2] if not truthy(internal_operator_p(_step_name(s)))]
    rt.charge_cells(len(steps))
    return lisp_list(steps)
