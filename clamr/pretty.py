"""Pretty-printing messages for people (the ``watch`` CLI and logs).

The layout fills lines greedily up to a width, keeps each keyword with its
value, and indents continuation lines Lisp style, so the paper's request
comes out much as the design document shows it.  The output is still valid
CLAMR once joined on one line.
"""

from __future__ import annotations

from .codec import encode_text, encode_value, read_sexpr
from .model import AnyMessage
from .symbols import Keyword, Symbol
from .values import Value

__all__ = ["pretty", "pretty_value"]


def _units(items: tuple[Value, ...]) -> list[tuple[Value, ...]]:
    units: list[tuple[Value, ...]] = []
    i = 0
    while i < len(items):
        if type(items[i]) is Keyword and i + 1 < len(items):
            units.append((items[i], items[i + 1]))
            i += 2
        else:
            units.append((items[i],))
            i += 1
    return units


def _unit_text(unit: tuple[Value, ...], col: int, width: int) -> str:
    if len(unit) == 2:
        key = encode_value(unit[0]) + " "
        return key + pretty_value(unit[1], col + len(key), width)
    return pretty_value(unit[0], col, width)


def pretty_value(value: Value, col: int = 0, width: int = 80) -> str:
    """``value`` laid out to fit ``width`` columns when it starts at column ``col``.

    Lines after the first are returned with their absolute indentation.
    """
    flat = encode_value(value)
    if type(value) is not tuple or col + len(flat) <= width or not value:
        return flat
    indent = col + 2 if type(value[0]) is Symbol else col + 1
    lines = ["("]
    broke = False  # the previous unit spanned several lines: start the next on a new one

    def end_col() -> int:
        return len(lines[-1]) + (col if len(lines) == 1 else 0)

    for i, unit in enumerate(_units(value)):
        flat_unit = " ".join(encode_value(v) for v in unit)
        if i == 0:
            text = _unit_text(unit, end_col(), width)
            parts = text.split("\n")
            lines[-1] += parts[0]
        elif not broke and end_col() + 1 + len(flat_unit) <= width:
            lines[-1] += " " + flat_unit
            parts = [flat_unit]
        else:
            text = _unit_text(unit, indent, width)
            parts = text.split("\n")
            lines.append(" " * indent + parts[0])
        lines.extend(parts[1:])
        broke = len(parts) > 1
    lines[-1] += ")"
    return "\n".join(lines)


def pretty(message: AnyMessage, width: int = 80) -> str:
    """A message over several lines, each at most ``width`` columns where possible."""
    return pretty_value(read_sexpr(encode_text(message)), 0, width)
