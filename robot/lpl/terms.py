"""Atoms, tasks and plan steps as the LPL holds them.

The planner's plain form is shared with ``shop`` and ``clamr.to_plain``:
a tuple of upper-case symbol strings, e.g. ``('!MOVE', 'ROBOT1', 'NODE1',
'NODE6')``.  Map ids are matched case-insensitively (SHOP2 upper-cases every
symbol it reads), so ``NODE6`` in a plan is ``node6`` on the map.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TypeAlias

from clamr.symbols import TASK_NAME_PATTERN

from ..errors import BadTaskError

__all__ = ["Atom", "Step", "SYMBOL_RE", "parse_atom", "format_atom", "normalise_atom", "atoms_key"]

Atom: TypeAlias = tuple[str, ...]
Step: TypeAlias = tuple[str, ...]

#: The symbols a task may hold: CLAMR's one rule for a task name or a name
#: (:data:`clamr.symbols.TASK_NAME_PATTERN`), which the workstation applies too.
SYMBOL_RE = TASK_NAME_PATTERN


def normalise_atom(parts: Sequence[object], what: str = "atom") -> Atom:
    """Upper-case every symbol of a flat atom and check its shape."""
    out: list[str] = []
    for part in parts:
        text = str(part)
        if not SYMBOL_RE.fullmatch(text):
            raise BadTaskError(f"{what}: expected symbols like robot1 or node11, found {text!r}")
        out.append(text.upper())
    if not out:
        raise BadTaskError(f"{what}: expected a non-empty atom, found ()")
    return tuple(out)


def parse_atom(text: str, what: str = "task") -> Atom:
    """Read ``"(unload robot1 block1 node11)"`` into ``('UNLOAD', 'ROBOT1', ...)``.

    Only flat atoms: a task on the command line names a task and its
    arguments, nothing is ever evaluated.
    """
    body = text.strip()
    if not (body.startswith("(") and body.endswith(")")):
        raise BadTaskError(f"{what}: expected a parenthesised atom like (unload robot1 block1 node11), found {text!r}")
    inner = body[1:-1]
    if "(" in inner or ")" in inner:
        raise BadTaskError(f"{what}: expected a flat atom without nested lists, found {text!r}")
    return normalise_atom(inner.split(), what)


def format_atom(atom: Iterable[str]) -> str:
    """``('!MOVE', 'ROBOT1')`` -> ``'(!MOVE ROBOT1)'``, the way SHOP2 prints it."""
    return "(" + " ".join(atom) + ")"


def atoms_key(atoms: Iterable[Atom]) -> tuple[Atom, ...]:
    """A canonical, order-free key for a set of facts."""
    return tuple(sorted(set(atoms)))
