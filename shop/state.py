"""The world state: facts indexed by predicate and by argument, undo by trail.

SHOP2's default state keeps, per predicate, a list to whose front new facts are
pushed; deleting keeps the order of the rest, and undoing a deletion pushes the
fact back to the front.  Which fact is enumerated first decides which plan is
found first, so we keep exactly that order: each predicate (and each
``(predicate, position, value)`` index bucket) is an insertion-ordered dict, and
SHOP2's list order is that dict read backwards.  All buckets share one notion
of "last inserted", so a bucket read backwards lists its facts in the same
relative order as the whole predicate.

Facts are told apart as SHOP2 tells them apart, by Lisp's EQUAL: ``(g 1)``
and ``(g 1.0)`` are two facts, and neither is ``(g 1.0d0)``.  Each dict maps
a fact's :func:`~shop.eql.fact_key` (the fact itself when it holds only
symbols and integers) to the fact.  The per-argument index buckets are
keyed by the argument as Python compares it, so the bucket of ``1`` also
holds the facts with ``1.0`` there: a bucket is a superset, and the prover
compares each fact it reads by type as well as value.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any, Final

from .eql import fact_key
from .terms import Atom, Term

__all__ = ["State"]

Key = tuple[Term, ...]
"""An index key: ``(pred, position, value)`` or, inside a list argument, ``(pred, position, index, value)``."""

_ADD: Final = 0
_DEL: Final = 1

Bucket = dict[object, Atom]
"""Facts by their :func:`~shop.eql.fact_key`, in insertion order (SHOP2's order read backwards)."""


def _keys(atom: Atom) -> list[Key]:
    """Index keys of ATOM: (pred, i, arg) and, for list arguments, (pred, i, j, element)."""
    pred = atom[0]
    keys: list[Key] = []
    for i in range(1, len(atom)):
        a = atom[i]
        keys.append((pred, i, a))
        if type(a) is tuple:
            for j, e in enumerate(a):
                if type(e) is not tuple:
                    keys.append((pred, i, j, e))
    return keys


class State:
    """A mutable set of ground atoms with SHOP2's enumeration order."""

    __slots__ = ("by_pred", "index", "trail", "version", "stamps")

    def __init__(self, atoms: Iterable[Atom] = ()) -> None:
        self.by_pred: dict[Term, Bucket] = {}
        self.index: dict[Key, Bucket] = {}
        #: the changes since the start, oldest first, three entries each: the atom, its key and
        #: whether it was added (_ADD) or deleted (_DEL); flat, so recording a change allocates
        #: no tuple for the collector to track while the run lasts
        self.trail: list[Any] = []
        #: counts the changes of the facts; STAMPS[pred] is the count when PRED's facts last
        #: changed (what is worked out from some predicates' facts is kept while their stamps stay)
        self.version = 0
        self.stamps: dict[Term, int] = {}
        for atom in atoms:
            self._insert(atom, fact_key(atom))

    # -- raw operations (no trail) -------------------------------------------
    def _insert(self, atom: Atom, fkey: object) -> None:
        pred = atom[0]
        d = self.by_pred.get(pred)
        if d is None:
            d = self.by_pred[pred] = {}
        elif fkey in d:
            # SHOP2 would push a duplicate to the front; moving it keeps the
            # first-enumerated position identical
            del d[fkey]
        d[fkey] = atom
        index: dict[Key, Bucket] = self.index
        # the keys of _keys(atom), inline: this runs for every effect applied or undone
        for i in range(1, len(atom)):
            a = atom[i]
            key: Key = (pred, i, a)
            b = index.get(key)
            if b is None:
                index[key] = {fkey: atom}
            else:
                if fkey in b:
                    del b[fkey]
                b[fkey] = atom
            if type(a) is tuple:
                for j, e in enumerate(a):
                    if type(e) is not tuple:
                        key = (pred, i, j, e)
                        b = index.get(key)
                        if b is None:
                            index[key] = {fkey: atom}
                        else:
                            if fkey in b:
                                del b[fkey]
                            b[fkey] = atom

    def _remove(self, atom: Atom, fkey: object) -> None:
        pred = atom[0]
        del self.by_pred[pred][fkey]
        index: dict[Key, Bucket] = self.index
        for i in range(1, len(atom)):
            a = atom[i]
            del index[(pred, i, a)][fkey]
            if type(a) is tuple:
                for j, e in enumerate(a):
                    if type(e) is not tuple:
                        del index[(pred, i, j, e)][fkey]

    # -- planner operations ------------------------------------------------------
    def __contains__(self, atom: Atom) -> bool:
        d = self.by_pred.get(atom[0])
        if d is None:
            return False
        # fact_key, inline for the common atom of symbols and integers: protections are
        # looked up after every operator
        for e in atom:
            te = type(e)
            if te is not str and te is not int:
                return fact_key(atom) in d
        return atom in d

    def add(self, atom: Atom) -> None:
        """Add ATOM unless present, recording the change for undo."""
        self.add_keyed(atom, fact_key(atom))

    def delete(self, atom: Atom) -> None:
        """Delete ATOM if present, recording the change for undo."""
        self.delete_keyed(atom, fact_key(atom))

    def add_keyed(self, atom: Atom, fkey: object) -> None:
        """:meth:`add` of ATOM whose :func:`~shop.eql.fact_key` is FKEY."""
        d = self.by_pred.get(atom[0])
        if d is not None and fkey in d:
            return
        trail = self.trail
        trail.append(atom)
        trail.append(fkey)
        trail.append(_ADD)
        self.version += 1
        self.stamps[atom[0]] = self.version
        self._insert(atom, fkey)

    def delete_keyed(self, atom: Atom, fkey: object) -> None:
        """:meth:`delete` of ATOM whose :func:`~shop.eql.fact_key` is FKEY."""
        d = self.by_pred.get(atom[0])
        if d is None:
            return
        stored = d.get(fkey)
        if stored is None:
            return
        trail = self.trail
        trail.append(stored)
        trail.append(fkey)
        trail.append(_DEL)
        self.version += 1
        self.stamps[atom[0]] = self.version
        self._remove(stored, fkey)

    def renew(self, atoms: list[Atom], keys: list[object]) -> None:
        """What deleting ATOMS (whose keys are KEYS) in order and then undoing that does: each
        present one is put first in SHOP2's order, the first of ATOMS foremost.

        An atom that is already first (the last inserted of its predicate, so
        of every index bucket holding it) stays, and then nothing changes:
        no stamp moves, so nothing worked out from the facts is redone.
        """
        by_pred = self.by_pred
        index = self.index
        changed: list[Term] = []
        for n in range(len(atoms) - 1, -1, -1):
            atom = atoms[n]
            fkey = keys[n]
            pred = atom[0]
            d = by_pred.get(pred)
            if d is None:
                continue
            stored = d.get(fkey)
            if stored is None:
                continue
            if next(reversed(d)) == fkey:
                continue
            changed.append(pred)
            # (each bucket maps FKEY to STORED: deleting and putting it back moves it last,
            # by native dict operations where ``pop`` is a method call)
            del d[fkey]
            d[fkey] = stored
            for i in range(1, len(stored)):
                a = stored[i]
                b = index[(pred, i, a)]
                del b[fkey]
                b[fkey] = stored
                if type(a) is tuple:
                    for j, e in enumerate(a):
                        if type(e) is not tuple:
                            b = index[(pred, i, j, e)]
                            del b[fkey]
                            b[fkey] = stored
        if changed:
            self.version += 1
            version = self.version
            for pred in changed:
                self.stamps[pred] = version

    def tag(self) -> int:
        """Where the changes from now on begin (for :meth:`retract`)."""
        return len(self.trail)

    def retract(self, tag: int) -> None:
        """Undo every change made since TAG, most recent first."""
        trail = self.trail
        if len(trail) > tag:
            self.version += 1
        version = self.version
        stamps = self.stamps
        while len(trail) > tag:
            kind: int = trail.pop()
            fkey = trail.pop()
            atom: Atom = trail.pop()
            stamps[atom[0]] = version
            if kind == _ADD:
                self._remove(atom, fkey)
            else:
                self._insert(atom, fkey)

    # -- enumeration --------------------------------------------------------------
    def candidates(self, pred: Term, bound: list[Key]) -> Bucket | None:
        """The smallest bucket holding every fact of PRED with the BOUND index keys (and
        perhaps others: see the module's docstring); read its values."""
        best = self.by_pred.get(pred)
        if best is None:
            return None
        if bound:
            index = self.index
            for key in bound:
                b = index.get(key)
                if b is None or not b:
                    return None
                if len(b) < len(best):
                    best = b
        return best

    def atoms(self) -> list[Atom]:
        """All facts, each predicate's facts in SHOP2's order."""
        out: list[Atom] = []
        for d in self.by_pred.values():
            out.extend(reversed(d.values()))
        return out

    def atoms_in_order(self, pred: Term) -> Iterator[Atom]:
        d = self.by_pred.get(pred)
        return reversed(list(d.values())) if d else iter(())

    def copy(self) -> State:
        s = State()
        s.by_pred = {k: dict(v) for k, v in self.by_pred.items()}
        s.index = {k: dict(v) for k, v in self.index.items()}
        return s
