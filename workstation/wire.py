"""CLAMR values to and from the planner's plain data, for the plan pipeline.

Kept apart from the server because it is pure: what a PLAN request's
values become in a problem file, and what plan steps become on the wire.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import clamr
from clamr import Keyword, Symbol
from shop import LispString
from workstation.errors import RequestError
from workstation.problem import (
    LISP_CONSTANTS,
    SYMBOL_PATTERN,
    TASK_HEAD_PATTERN,
    Limits,
    PlanRequest,
    make_plan_request,
)

__all__ = ["to_request_value", "plan_to_wire", "plan_request_of"]


def to_request_value(value: object) -> object:
    """A CLAMR value as the problem writer's plain data; strings are refused.

    Symbols become their names, keywords ``:name``; a CLAMR string has no
    place in a planning problem, so it is reported instead of passed on.
    """
    if isinstance(value, Symbol):
        return value.name
    if isinstance(value, Keyword):
        return ":" + value.name
    if isinstance(value, tuple):
        return tuple(to_request_value(v) for v in value)
    if isinstance(value, str):
        raise RequestError(f"expected symbols, numbers and lists in a PLAN request, found the string {value[:40]!r}")
    return value


#: Names already checked, by the role they were checked for: an argument (any name), a predicate or
#: domain (a name, not NIL or T), a task (a task name, not NIL or T). Robots repeat the same few
#: names, so most of a request's checks are one dictionary look-up each. Only names that passed go in.
_ARGUMENT_NAMES: dict[str, None] = {}
_HEAD_NAMES: dict[str, None] = {}
_TASK_NAMES: dict[str, None] = {}
_NAMES_MAX = 16_384
_DEFAULT_LIMITS = Limits()


def _known(name: str, known: dict[str, None], pattern: Any, constant_allowed: bool) -> bool:
    """Whether ``name`` passes ``pattern`` (and is not a Lisp constant unless allowed); remembered when it does."""
    if name in known:
        return True
    if pattern.fullmatch(name) is None or (not constant_allowed and name.lower() in LISP_CONSTANTS):
        return False
    if len(known) >= _NAMES_MAX:
        known.clear()
    known[name] = None
    return True


def _flat_terms(items: object, heads: dict[str, None], head_pattern: Any, limits: Limits,
                count: int) -> tuple[tuple[tuple[str, ...], ...], int] | None:
    """``items`` as tuples of names when every one is a non-empty flat tuple of good CLAMR symbols, else None."""
    if type(items) is not tuple:
        return None
    out = []
    for item in items:
        if type(item) is not tuple or not item:
            return None
        head = item[0]
        if type(head) is not Symbol or not _known(head.name, heads, head_pattern, False):
            return None
        names = [head.name]
        for value in item[1:]:
            if type(value) is not Symbol or not _known(value.name, _ARGUMENT_NAMES, SYMBOL_PATTERN, True):
                return None
            names.append(value.name)
        out.append(tuple(names))
        count += len(item)
    if count > limits.max_atoms:
        return None
    return tuple(out), count


def _flat_request(params: Mapping[str, Any], limits: Limits) -> PlanRequest | None:
    """The request of the usual shape (symbols only, flat facts and tasks, within the limits), else None."""
    domain, problem = params.get("domain"), params.get("problem")
    if type(domain) is not Symbol or not _known(domain.name, _HEAD_NAMES, SYMBOL_PATTERN, False):
        return None
    if problem is not None and (type(problem) is not Symbol
                                or not _known(problem.name, _HEAD_NAMES, SYMBOL_PATTERN, False)):
        return None
    state, tasks = params.get("state", ()), params.get("tasks", ())
    if type(state) is not tuple or len(state) > limits.max_facts:
        return None
    if type(tasks) is not tuple or not tasks or len(tasks) > limits.max_tasks:
        return None
    facts = _flat_terms(state, _HEAD_NAMES, SYMBOL_PATTERN, limits, 0)
    if facts is None:
        return None
    task_terms = _flat_terms(tasks, _TASK_NAMES, TASK_HEAD_PATTERN, limits, facts[1])
    if task_terms is None:
        return None
    return PlanRequest(domain=domain.name, problem=problem.name if problem is not None else "problem",
                       state=facts[0], tasks=task_terms[0])


def plan_request_of(params: Mapping[str, Any], limits: Limits = _DEFAULT_LIMITS) -> PlanRequest:
    """The checked :class:`PlanRequest` of a REQUEST PLAN's ``:params``; raises what :func:`make_plan_request` raises.

    Most requests are flat lists of symbols: those are checked in one walk
    over the CLAMR values, each name against the same patterns as
    :func:`make_plan_request` (remembered once passed), giving the same
    request. Anything else (numbers, nested lists, keywords, strings, a
    name that fails, a limit reached) takes the general path, which says
    what is wrong.
    """
    fast = _flat_request(params, limits)
    if fast is not None:
        return fast
    return make_plan_request(
        to_request_value(params.get("domain")) if params.get("domain") is not None else None,
        to_request_value(params.get("problem")) if params.get("problem") is not None else None,
        to_request_value(params.get("state", ())),
        to_request_value(params.get("tasks", ())),
        limits,
    )


#: Plan symbols already made wire symbols (immutable, so shared): plans repeat the same few names.
_WIRE_SYMBOLS: dict[str, Symbol] = {}
_WIRE_SYMBOLS_MAX = 4096


def _wire_symbol(name: str) -> Symbol:
    symbol = _WIRE_SYMBOLS.get(name)
    if symbol is None:
        symbol = Symbol(name.lower())  # validates; a name CLAMR cannot carry raises here, uncached
        if len(_WIRE_SYMBOLS) >= _WIRE_SYMBOLS_MAX:
            _WIRE_SYMBOLS.clear()
        _WIRE_SYMBOLS[name] = symbol
    return symbol


def plan_to_wire(steps: tuple[tuple[Any, ...], ...]) -> list[tuple[Any, ...]]:
    """Plan steps as CLAMR values: symbols lower case (as in the paper's exchange).

    A step of plain names only (nearly all of them) is converted by cache
    look-ups alone; anything else (numbers, strings, nested lists) takes the
    general walk, with the same result.
    """
    cached = _WIRE_SYMBOLS.get
    out: list[tuple[Any, ...]] = []
    for step in steps:
        symbols = [cached(item) if type(item) is str else None for item in step]
        out.append(tuple(symbols) if None not in symbols else _convert(step))
    return out


def _convert(item: Any) -> Any:
    if isinstance(item, tuple):
        return tuple(_convert(i) for i in item)
    if isinstance(item, LispString):
        return clamr.Text(item)  # sent as a CLAMR string, not taken for a symbol's name
    if isinstance(item, str):
        return _wire_symbol(item)
    return item
