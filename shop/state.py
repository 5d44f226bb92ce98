"""The world state: facts indexed by predicate and by argument, undo by trail.

SHOP2's default state keeps, per predicate, a list to whose front new facts are
pushed; deleting keeps the order of the rest, and undoing a deletion pushes the
fact back to the front.  Which fact is enumerated first decides which plan is
found first, so we keep exactly that order: each predicate (and each
``(predicate, position, value)`` index bucket) is an insertion-ordered dict, and
SHOP2's list order is that dict read backwards.  All buckets share one notion
of "last inserted", so a bucket read backwards lists its facts in the same
relative order as the whole predicate.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from .terms import Atom, Term

__all__ = ["State"]

Key = tuple[Term, ...]
"""An index key: ``(pred, position, value)`` or, inside a list argument, ``(pred, position, index, value)``."""

_ADD = 0
_DEL = 1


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
        self.by_pred: dict[Term, dict[Atom, None]] = {}
        self.index: dict[Key, dict[Atom, None]] = {}
        self.trail: list[tuple[int, Atom]] = []
        #: counts the changes of the facts; STAMPS[pred] is the count when PRED's facts last
        #: changed (what is worked out from some predicates' facts is kept while their stamps stay)
        self.version = 0
        self.stamps: dict[Term, int] = {}
        for atom in atoms:
            self._insert(atom)

    # -- raw operations (no trail) -------------------------------------------
    def _insert(self, atom: Atom) -> None:
        pred = atom[0]
        d = self.by_pred.get(pred)
        if d is None:
            d = self.by_pred[pred] = {}
        elif atom in d:
            # SHOP2 would push a duplicate to the front; moving it keeps the
            # first-enumerated position identical
            del d[atom]
        d[atom] = None
        index: dict[Key, dict[Atom, None]] = self.index
        # the keys of _keys(atom), inline: this runs for every effect applied or undone
        for i in range(1, len(atom)):
            a = atom[i]
            key: Key = (pred, i, a)
            b = index.get(key)
            if b is None:
                index[key] = {atom: None}
            else:
                if atom in b:
                    del b[atom]
                b[atom] = None
            if type(a) is tuple:
                for j, e in enumerate(a):
                    if type(e) is not tuple:
                        key = (pred, i, j, e)
                        b = index.get(key)
                        if b is None:
                            index[key] = {atom: None}
                        else:
                            if atom in b:
                                del b[atom]
                            b[atom] = None

    def _remove(self, atom: Atom) -> None:
        pred = atom[0]
        del self.by_pred[pred][atom]
        index: dict[Key, dict[Atom, None]] = self.index
        for i in range(1, len(atom)):
            a = atom[i]
            del index[(pred, i, a)][atom]
            if type(a) is tuple:
                for j, e in enumerate(a):
                    if type(e) is not tuple:
                        del index[(pred, i, j, e)][atom]

    # -- planner operations ------------------------------------------------------
    def __contains__(self, atom: Atom) -> bool:
        d = self.by_pred.get(atom[0])
        return d is not None and atom in d

    def add(self, atom: Atom) -> None:
        """Add ATOM unless present, recording the change for undo."""
        d = self.by_pred.get(atom[0])
        if d is not None and atom in d:
            return
        self.trail.append((_ADD, atom))
        self.version += 1
        self.stamps[atom[0]] = self.version
        self._insert(atom)

    def delete(self, atom: Atom) -> None:
        """Delete ATOM if present, recording the change for undo."""
        d = self.by_pred.get(atom[0])
        if d is None or atom not in d:
            return
        self.trail.append((_DEL, atom))
        self.version += 1
        self.stamps[atom[0]] = self.version
        self._remove(atom)

    def tag(self) -> int:
        return len(self.trail)

    def retract(self, tag: int) -> None:
        """Undo every change made since TAG, most recent first."""
        trail = self.trail
        if len(trail) > tag:
            self.version += 1
        version = self.version
        stamps = self.stamps
        while len(trail) > tag:
            kind, atom = trail.pop()
            stamps[atom[0]] = version
            if kind == _ADD:
                self._remove(atom)
            else:
                self._insert(atom)

    # -- enumeration --------------------------------------------------------------
    def candidates(self, pred: Term, bound: list[Key]) -> dict[Atom, None] | None:
        """The smallest bucket holding every fact of PRED with the BOUND index keys."""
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
            out.extend(reversed(list(d)))
        return out

    def atoms_in_order(self, pred: Term) -> Iterator[Atom]:
        d = self.by_pred.get(pred)
        return reversed(list(d)) if d else iter(())

    def copy(self) -> State:
        s = State()
        s.by_pred = {k: dict(v) for k, v in self.by_pred.items()}
        s.index = {k: dict(v) for k, v in self.index.items()}
        return s
