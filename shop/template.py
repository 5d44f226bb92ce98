"""Substitution into a fixed term, worked out once: the term's *template*.

A method branch's task network, an operator's head and its effects are
substituted into at every search node that uses them, and the term is the
same each time; only the bindings change.  :func:`template` looks at the
term once and returns a function of the bindings that rebuilds only the
lists holding variables (a list of symbols and numbers in one ``map``) and
hands back every part without a variable as it is.

The bindings must be *final*: no value is itself a variable bound in the
same bindings (the planner's fast paths bind parameters to a ground task's
arguments and free variables to values already walked).  Then substituting
is what :func:`~shop.unify.walk` computes, an equal term.  A term holding a
dotted list is left to ``walk``.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Any, Final

from .model import ORDERED, TASK, UNORDERED
from .terms import Dotted, SingleFloat, Term, is_ground, term_variables
from .unify import Env, ground, walk

__all__ = ["Subst", "template", "net_templates", "ground_under", "substituted"]

Subst = Callable[[Env], Term]
"""A compiled substitution: the term with the bindings of ENV put in."""

_PLAIN: Final = (str, int, float, SingleFloat, Fraction)


def _is_var(x: Any) -> bool:
    return type(x) is str and x[:1] == "?"


def _has_dotted(t: Any) -> bool:
    if type(t) is Dotted:
        return True
    return type(t) is tuple and any(_has_dotted(e) for e in t)


def template(term: Term) -> Subst:
    """The substitution into TERM, as a function of final bindings (see the module's docstring)."""
    if _has_dotted(term):
        return lambda env: walk(term, env)
    return _compile(term)


def _compile(t: Any) -> Subst:
    if _is_var(t):
        var: str = t
        return lambda env: env.get(var, var)
    if type(t) is not tuple or is_ground(t):
        return lambda env: t
    if all(type(e) in _PLAIN for e in t):  # symbols and numbers only (a Lisp string is not a str)
        flat: tuple[Any, ...] = t

        def subst_flat(env: Env) -> Term:
            return substituted(flat, env)
        return subst_flat
    variables = tuple((i, e) for i, e in enumerate(t) if _is_var(e))
    parts = tuple((i, _compile(e)) for i, e in enumerate(t) if type(e) is tuple and not is_ground(e))
    whole: tuple[Any, ...] = t

    def subst(env: Env) -> Term:
        out = list(whole)
        for i, v in variables:
            out[i] = env.get(v, v)
        for i, f in parts:
            out[i] = f(env)
        return tuple(out)
    return subst


def substituted(flat: tuple[Any, ...], env: Env) -> tuple[Any, ...]:
    """The list FLAT of symbols and numbers with ENV's final bindings put in: each element's
    value if it is a bound variable, else itself.  (A compiled loop: ``tuple(map(env.get, flat,
    flat))`` made a map and a bound method per call and called ``get`` through Python's API.)"""
    values: dict[Any, Any] = env
    return tuple([values.get(e, e) for e in flat])


def _structural(net: Any) -> bool:
    """Whether every position of NET that the task-network rules read is fixed (no variable there).

    Those are the kind of each network, each element being a list, and the
    second element of each task (``:immediate`` or the name).  Then making a
    substituted network's first tasks ``:immediate`` is making the
    unsubstituted network's and then substituting.
    """
    if type(net) is not tuple or not net:
        return False
    kind = net[0]
    if kind == TASK:
        return len(net) > 1 and not _is_var(net[1]) and type(net[1]) is not tuple
    if kind in (ORDERED, UNORDERED):
        return all(_structural(e) for e in net[1:])
    return False


def net_templates(tasks: Term, force: Callable[[Term], list[Term]]) -> tuple[list[Subst], list[str]] | None:
    """The templates of the networks FORCE makes of TASKS (its reductions with their first tasks
    :immediate), and TASKS' variables; None if a variable stands where FORCE looks."""
    if not _structural(tasks) or _has_dotted(tasks):
        return None
    return [_compile(r) for r in force(tasks)], term_variables(tasks)


def ground_under(variables: list[str], env: Env) -> bool:
    """Whether a term whose variables are VARIABLES is ground once ENV's final bindings are put in."""
    for v in variables:
        val: Any = env.get(v, v)
        tv = type(val)
        if tv is str:
            if val[:1] == "?":
                return False
        elif (tv is tuple or tv is Dotted) and not ground(val):
            return False
    return True
