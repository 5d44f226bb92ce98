"""The plan library (paper, Fig. 3): plans the robot already has.

Each plan the LPL receives is stored under its domain, its tasks and the
relevant state it was made for.  A lookup finds the plan for the same task
in an equivalent state first (same relevant facts, in any order), then any
other plan for the same task; either way the plan must pass the validator
against the *current* state before it is reused.  The library is bounded
(least recently used plans go first: the robot has 32 MB of flash) and
persisted with atomic writes.  A corrupt file is set aside and reported,
never fatal: the robot starts with an empty library and asks again.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import PlanLibraryError
from .persist import CorruptDocument, read_document, remove_stale_temporaries, set_aside, write_document
from .terms import Atom, Step, atoms_key

__all__ = ["PlanLibrary", "LibraryEntry", "LibraryKey", "Validator", "LibraryReport"]

#: (domain, tasks, canonical relevant state)
LibraryKey = tuple[str, tuple[Atom, ...], tuple[Atom, ...]]

#: validator(domain, state, tasks, steps) -> True when the plan applies.
Validator = Callable[[str, Sequence[Atom], Sequence[Atom], Sequence[Step]], bool]

_KIND = "khepera-plan-library"
_VERSION = 1
DEFAULT_CAPACITY = 32
#: Largest library file the robot will read (32 plans of a few KiB each fit easily).
MAX_FILE_BYTES = 4 * 1024 * 1024


@dataclass
class LibraryEntry:
    """One stored plan and where it came from."""

    domain: str
    tasks: tuple[Atom, ...]
    state: tuple[Atom, ...]
    steps: tuple[Step, ...]
    source: str = "workstation"
    stored_at: float = field(default_factory=time.time)
    uses: int = 0

    @property
    def key(self) -> LibraryKey:
        return (self.domain, self.tasks, self.state)

    def to_json(self) -> dict[str, Any]:
        return {
            "domain": self.domain,
            "tasks": [list(t) for t in self.tasks],
            "state": [list(f) for f in self.state],
            "steps": [list(s) for s in self.steps],
            "source": self.source,
            "stored_at": self.stored_at,
            "uses": self.uses,
        }

    @classmethod
    def from_json(cls, raw: Any) -> LibraryEntry:
        if not isinstance(raw, dict):
            raise CorruptDocument(f"expected a library entry object, found {type(raw).__name__}")
        try:
            return cls(
                domain=_sym(raw["domain"]),
                tasks=tuple(_atom(t) for t in raw["tasks"]),
                state=atoms_key(_atom(f) for f in raw["state"]),
                steps=tuple(_atom(s) for s in raw["steps"]),
                source=str(raw.get("source", "workstation")),
                stored_at=float(raw.get("stored_at", 0.0)),
                uses=int(raw.get("uses", 0)),
            )
        except (KeyError, TypeError, ValueError, CorruptDocument) as exc:
            raise CorruptDocument(f"expected a library entry with domain, tasks, state, steps: {exc}") from None


def _sym(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise CorruptDocument(f"expected a symbol, found {value!r}")
    return value.upper()


def _atom(value: Any) -> Atom:
    if not isinstance(value, list) or not value:
        raise CorruptDocument(f"expected a non-empty list of symbols, found {value!r}")
    return tuple(_sym(v) for v in value)


@dataclass
class LibraryReport:
    """Something the library wants a person to know (a corrupt file set aside)."""

    message: str
    set_aside_as: Path | None = None


class PlanLibrary:
    """A bounded, persistent, validated store of plans."""

    def __init__(
        self,
        path: Path | None = None,
        capacity: int = DEFAULT_CAPACITY,
        validator: Validator | None = None,
    ) -> None:
        if capacity < 1:
            raise PlanLibraryError(f"expected a library capacity of at least 1, found {capacity}")
        self.path = path
        self.capacity = capacity
        self.validator = validator
        self.reports: list[LibraryReport] = []
        self.hits = 0
        self.misses = 0
        self.rejected = 0
        self._entries: OrderedDict[LibraryKey, LibraryEntry] = OrderedDict()
        if path is not None:
            self._load(path)

    # -- queries ------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._entries)

    def entries(self) -> list[LibraryEntry]:
        """All entries, least recently used first."""
        return list(self._entries.values())

    def lookup(self, domain: str, tasks: Sequence[Atom], state: Sequence[Atom]) -> LibraryEntry | None:
        """A stored plan that applies to ``tasks`` from ``state``, or None.

        The exact key is tried first; then every plan for the same tasks,
        most recently used first.  A plan the validator rejects is skipped
        (and counted in ``rejected``), not deleted: it may fit a later state.
        """
        domain, tasks_t, state_t = domain.upper(), tuple(tasks), atoms_key(state)
        exact = self._entries.get((domain, tasks_t, state_t))
        candidates: list[LibraryEntry] = [exact] if exact is not None else []
        candidates += [
            e
            for e in reversed(self._entries.values())
            if e is not exact and e.domain == domain and e.tasks == tasks_t
        ]
        for entry in candidates:
            if self.validator is None or self.validator(domain, list(state), list(tasks_t), entry.steps):
                entry.uses += 1
                self._entries.move_to_end(entry.key)
                self.hits += 1
                return entry
            self.rejected += 1
        self.misses += 1
        return None

    # -- updates ------------------------------------------------------------

    def store(
        self,
        domain: str,
        tasks: Sequence[Atom],
        state: Sequence[Atom],
        steps: Sequence[Step],
        source: str = "workstation",
    ) -> LibraryEntry:
        """Keep a plan (replacing one with the same key) and persist the library."""
        entry = LibraryEntry(domain.upper(), tuple(tasks), atoms_key(state), tuple(steps), source)
        self._entries.pop(entry.key, None)
        self._entries[entry.key] = entry
        while len(self._entries) > self.capacity:
            self._entries.popitem(last=False)
        self.save()
        return entry

    def save(self) -> None:
        """Write the library to its file (no-op for an in-memory library)."""
        if self.path is None:
            return
        write_document(self.path, _KIND, _VERSION, [e.to_json() for e in self._entries.values()])

    # -- loading ------------------------------------------------------------

    def _load(self, path: Path) -> None:
        remove_stale_temporaries(path)
        try:
            body = read_document(path, _KIND, _VERSION, MAX_FILE_BYTES)
            if body is None:
                return
            if not isinstance(body, list):
                raise CorruptDocument(f"{path}: expected a list of entries, found {type(body).__name__}")
            entries = [LibraryEntry.from_json(raw) for raw in body]
        except CorruptDocument as exc:
            moved = set_aside(path)
            message = f"plan library {path} was corrupt ({exc}); set aside as {moved.name}, starting empty"
            self.reports.append(LibraryReport(message, moved))
            return
        for entry in entries[-self.capacity :]:
            self._entries[entry.key] = entry
