"""CLAMR values to and from the planner's plain data, for the plan pipeline.

Kept apart from the server because it is pure: what a PLAN request's
values become in a problem file, and what plan steps become on the wire.
"""

from __future__ import annotations

from typing import Any

import clamr
from clamr import Keyword, Symbol
from shop import LispString
from workstation.errors import RequestError

__all__ = ["to_request_value", "plan_to_wire"]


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
