"""The domain registry: a directory of ``.lisp`` files, each defining domains.

A robot names a domain; it never uploads one. The registry maps a domain's
name (as written in its ``defdomain`` form, case-insensitive) to the file
that defines it, so the planner loads only files the operator put there.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from workstation.errors import SetupError, UnknownDomainError

__all__ = ["DomainRegistry", "DomainEntry", "default_domains_dir", "domain_names_in"]

_DEFDOMAIN = re.compile(r"\(\s*defdomain\s+(?:\(\s*)?([^\s()]+)", re.IGNORECASE)


def _strip_comments(text: str) -> str:
    """Remove ``;`` line comments and ``#| |#`` block comments, keeping strings."""
    out: list[str] = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(text[i : j + 1])
            i = j + 1
        elif ch == ";":
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("#|", i):
            j = text.find("|#", i + 2)
            i = n if j < 0 else j + 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def domain_names_in(path: Path) -> list[str]:
    """Names of the domains a Lisp file defines, in file order, lower case."""
    text = _strip_comments(path.read_text(encoding="utf-8", errors="replace"))
    return [m.group(1).lower() for m in _DEFDOMAIN.finditer(text)]


def default_domains_dir() -> Path:
    """The domains that ship with the project: ``shop/domains``, else ours."""
    here = Path(__file__).resolve().parent
    shipped = here.parent / "shop" / "domains"
    if shipped.is_dir() and any(shipped.glob("*.lisp")):
        return shipped
    return here / "domains"


@dataclass(frozen=True)
class DomainEntry:
    """One registered domain: its name and the file that defines it."""

    name: str
    path: Path


class DomainRegistry:
    """Domains found in one directory, rescanned when the directory changes."""

    def __init__(self, directory: Path | None = None) -> None:
        self.directory = (directory or default_domains_dir()).resolve()
        if not self.directory.is_dir():
            raise SetupError(f"expected a directory of .lisp domain files, found no directory {self.directory}")
        self._stamp: tuple[tuple[str, float], ...] | None = None
        self._entries: dict[str, DomainEntry] = {}
        self._scan()

    def _current_stamp(self) -> tuple[tuple[str, float], ...]:
        return tuple(sorted((p.name, p.stat().st_mtime) for p in self.directory.glob("*.lisp")))

    def _scan(self) -> None:
        stamp = self._current_stamp()
        if stamp == self._stamp:
            return
        entries: dict[str, DomainEntry] = {}
        for path in sorted(self.directory.glob("*.lisp")):
            for name in domain_names_in(path):
                entries.setdefault(name, DomainEntry(name, path))
        self._entries = entries
        self._stamp = stamp

    def names(self) -> list[str]:
        """Every registered domain name, sorted."""
        self._scan()
        return sorted(self._entries)

    def lookup(self, name: str) -> DomainEntry:
        """The entry for ``name``; :class:`UnknownDomainError` lists the known ones."""
        self._scan()
        entry = self._entries.get(name.lower())
        if entry is None:
            known = ", ".join(sorted(self._entries)) or "none"
            raise UnknownDomainError(f"expected a domain this workstation knows ({known}), found {name!r}")
        return entry
