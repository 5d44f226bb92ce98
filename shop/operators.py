"""An operator's effects on a ground task, compiled once: which atoms, built how, in which order.

Most operators the planner applies meet a ground task with a head of
distinct variables (see :class:`~shop.fastpath.OpPlan`), and their effects
are fixed lists of atoms and ``(:protection ...)`` entries whose variables
the head and the precondition bind.  Then every effect is known in advance
up to the values put in its slots, and what SHOP2's TEMPDEL/TEMPADD make of
the lists (each entry once by EQUAL, the latest first) is known too unless
two entries could become EQUAL.  :func:`ground_effects` works that out per
operator:

- every value an effect can take is one element of a *source* tuple: the
  task itself (its name, then its arguments), the values of the
  precondition's free variables, then the effects' constants; so an atom
  is one ``itemgetter`` call on the source;
- the entries are split into atoms and protections, each kept in
  TEMPDEL/TEMPADD order (the planner deletes or adds all atoms, and handles
  all protections, each kind in that order: the two kinds never meet);
- a list whose entries pairwise differ in a fixed part (the predicate, the
  length or a constant) needs no de-duplication: none can be EQUAL to
  another whatever the values.

The planner applies such an operator in :meth:`Planner._apply_compiled
<shop.planner.Planner._apply_compiled>`; the general path stays the
reference (the fast-path tests compare them).
"""

from __future__ import annotations

from collections.abc import Callable
from operator import itemgetter
from typing import Any, Final

from .eql import same
from .fastpath import OpPlan, PerObject, fixed_heads, op_plan
from .model import Operator
from .terms import is_ground

__all__ = ["GroundEffects", "ground_effects", "split_entries"]

Build = Callable[[tuple[Any, ...]], Any]
"""Builds one effect (an atom, or a protection's atom) from the source tuple."""

PROTECTION: Final = ":PROTECTION"


class _Slot:
    """A place in the source tuple: a variable's value, or a constant (FIXED, its VALUE known)."""

    __slots__ = ("index", "fixed", "value")

    def __init__(self, index: int, fixed: bool = False, value: Any = None) -> None:
        self.index = index
        self.fixed = fixed
        self.value = value


Shape = Any
"""An entry as the compiler sees it: a ground atom, an atom of :class:`_Slot` elements, a :class:`_Slot`
(a protection's variable), or ``(:PROTECTION, shape)``."""


class GroundEffects:
    """An operator's compiled effects (see the module's docstring)."""

    __slots__ = ("fast", "free", "consts", "del_atoms", "del_prots", "add_atoms", "add_prots", "dedup_dels",
                 "dedup_adds", "dels_from", "adds_from")

    def __init__(self, fast: OpPlan, consts: tuple[Any, ...], dels: list[Shape], adds: list[Shape],
                 dels_from: int | None = None, adds_from: int | None = None) -> None:
        self.fast = fast
        #: where the source holds the deletions (additions) when they are a variable's value, a list
        #: known only when the task is (then DELS or ADDS is empty; see split_entries)
        self.dels_from = dels_from
        self.adds_from = adds_from
        #: the precondition's free variables, whose values follow the task's in the source
        self.free = fast.free
        #: the effects' constants, last in the source
        self.consts = consts
        del_atoms = [s for s in dels if not _is_protection(s)]
        del_prots = [s[1] for s in dels if _is_protection(s)]
        add_atoms = [s for s in adds if not _is_protection(s)]
        add_prots = [s[1] for s in adds if _is_protection(s)]
        #: whether two entries of a list may be EQUAL for some values: then TEMPDEL/TEMPADD are
        #: worked out per application (else they are the lists read backwards)
        self.dedup_dels = _may_repeat(del_atoms) or _may_repeat(del_prots)
        self.dedup_adds = _may_repeat(add_atoms) or _may_repeat(add_prots)
        for kind in (del_atoms, del_prots) if not self.dedup_dels else ():
            kind.reverse()
        for kind in (add_atoms, add_prots) if not self.dedup_adds else ():
            kind.reverse()
        self.del_atoms: list[Build] = [_builder(s) for s in del_atoms]
        self.del_prots: list[Build] = [_builder(s) for s in del_prots]
        self.add_atoms: list[Build] = [_builder(s) for s in add_atoms]
        self.add_prots: list[Build] = [_builder(s) for s in add_prots]


def _is_protection(shape: Shape) -> bool:
    return type(shape) is tuple and len(shape) == 2 and shape[0] == PROTECTION and type(shape[1]) is not str


def _builder(shape: Shape) -> Build:
    """The function building SHAPE's value from the source tuple."""
    if type(shape) is _Slot:
        return itemgetter(shape.index)
    if type(shape) is tuple and len(shape) >= 2 and type(shape[0]) is _Slot:
        return itemgetter(*[e.index for e in shape])
    value = shape  # a ground atom: itself each time

    def constant(_src: tuple[Any, ...]) -> Any:
        return value
    return constant


def _may_equal(a: Any, b: Any) -> bool:
    """Whether the shapes A and B may build EQUAL values (a variable's slot may hold anything)."""
    if type(a) is _Slot:
        if not a.fixed:
            return True
        a = a.value
    if type(b) is _Slot:
        if not b.fixed:
            return True
        b = b.value
    if type(a) is tuple and type(b) is tuple:
        return len(a) == len(b) and all(_may_equal(x, y) for x, y in zip(a, b))
    return same(a, b)


def _may_repeat(shapes: list[Shape]) -> bool:
    return any(_may_equal(shapes[i], shapes[j]) for i in range(len(shapes)) for j in range(i + 1, len(shapes)))


class _Compiler:
    """Turns entries into shapes over one source tuple; None where an entry is not of the simple kind."""

    def __init__(self, places: dict[str, int], start: int) -> None:
        self.places = places
        self.consts: list[Any] = []
        self.start = start

    def _constant(self, value: Any) -> _Slot:
        self.consts.append(value)
        return _Slot(self.start + len(self.consts) - 1, True, value)

    def _variable(self, var: str) -> _Slot | None:
        index = self.places.get(var)
        return None if index is None else _Slot(index)

    def atom(self, atom: Any) -> Shape | None:
        """An atom of fixed predicate, each element a variable of PLACES or a ground term."""
        if type(atom) is not tuple or not atom or type(atom[0]) is not str or atom[0][:1] == "?":
            return None
        if is_ground(atom):
            self.consts.append(atom)  # in the source only for the look at its keys (see GroundEffects)
            return atom
        shape: list[_Slot] = [self._constant(atom[0])]
        for e in atom[1:]:
            if type(e) is str and e[:1] == "?":
                slot = self._variable(e)
                if slot is None:
                    return None  # a variable nothing binds: left to the templates (it raises there)
                shape.append(slot)
            elif is_ground(e):
                shape.append(self._constant(e))
            else:
                return None  # a variable inside a list: left to the templates
        return tuple(shape)

    def entry(self, e: Any) -> Shape | None:
        if e[0] != PROTECTION:
            return self.atom(e)
        if len(e) != 2:
            return None
        inner = e[1]
        shape = self._variable(inner) if type(inner) is str and inner[:1] == "?" else self.atom(inner)
        return None if shape is None else (PROTECTION, shape)


def split_entries(value: Any) -> tuple[list[Any], list[Any]] | None:
    """A variable's list of effects as the planner applies it: its atoms and its protections'
    atoms, each in the list's order; None unless every entry is an atom or a ``(:protection
    atom)`` (no FORALL, no FAIL, nothing the general path reports as an error)."""
    if type(value) is not tuple:
        return None
    atoms: list[Any] = []
    prots: list[Any] = []
    for e in value:
        if type(e) is not tuple or not e:
            return None
        head = e[0]
        if head == PROTECTION:
            if len(e) != 2:
                return None
            prots.append(e[1])
        elif head == "FORALL":
            return None
        else:
            atoms.append(e)
    return atoms, prots


def _make(op: Operator) -> GroundEffects | None:
    fast = op_plan(op)
    if fast is None:
        return None
    places = {p: i + 1 for i, p in enumerate(fast.params)}
    for j, v in enumerate(fast.free):
        places[v] = len(fast.params) + 1 + j
    comp = _Compiler(places, len(fast.params) + 1 + len(fast.free))
    shapes: list[list[Shape]] = []
    sources: list[int | None] = []
    listed: Any
    for listed in (op.dels, op.adds):
        if type(listed) is str and listed in places:  # (!assert ?g): ?g's value is the list
            shapes.append([])
            sources.append(places[listed])
            continue
        if not fixed_heads(listed, ("FORALL", "FAIL")):
            return None
        out: list[Shape] = []
        for e in listed:
            shape = comp.entry(e)
            if shape is None:
                return None
            out.append(shape)
        shapes.append(out)
        sources.append(None)
    return GroundEffects(fast, tuple(comp.consts), shapes[0], shapes[1], sources[0], sources[1])


_GROUND_EFFECTS: Final[PerObject[Operator, GroundEffects | None]] = PerObject(_make)


def ground_effects(op: Operator) -> GroundEffects | None:
    """OP's :class:`GroundEffects`; None if its effects are not of the simple kind (or it has no
    :class:`~shop.fastpath.OpPlan`)."""
    return _GROUND_EFFECTS.get(op)

