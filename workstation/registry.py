"""The domain registry: a directory of ``.lisp`` files, each defining domains.

A robot names a domain; it never uploads one. The registry maps a domain's
name (as written in its ``defdomain`` form, case-insensitive) to the file
that defines it, so the planner loads only files the operator put there.

Each file is read with our own SHOP2 reader (nothing in it is executed), so
the registry also knows every task a domain can decompose and its arity.
The server checks a robot's tasks against that before any planner runs:
a task the domain does not define is the robot's mistake, and every backend
reports it the same way (SHOP2 itself would stop with a Lisp error, which
says nothing a robot can act on). A file our reader cannot read is still
registered by its ``defdomain`` names, without the task check, and the
planner reports what is wrong with it.

The registry also says where a request may hold a list. SHOP2 evaluates
``call``, ``eval`` and ``assign`` forms, ``:sort-by`` keys and costs after
substituting the bound values, so a list from a request that reached one
would run as Lisp. A value in a request's facts and tasks is therefore an
atom (a symbol or a number) unless the domain file declares, in a comment
SHOP2 never reads, that an argument takes structure::

    ;;; structured-arguments: (route 2) (visit-all 1)

(argument 2 of every ``route`` fact or task, argument 1 of ``visit-all``, for
every domain of the file). A declared list is written ``(quote LIST)``, so
where SHOP2 evaluates it, it is the list itself: a constant
(:meth:`DomainEntry.admit`; docs/security.md, "Data stays data").

A domain that takes a list apart by unification (SHOP2's depots example
matches ``(?goal . ?goals)`` against its goal list) cannot be given it quoted;
it declares ``;;; pattern-arguments: (achieve-goals 1)`` instead. Such a list
is written as sent, and is refused unless it is inert as Lisp: no list in it
may start with a name of a Lisp operator (:data:`LISP_OPERATORS`; under SBCL
the driver also checks every head against the running image), so evaluating
it can only fail on an undefined function, never call one.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import shop
from clamr.symbols import TASK_NAME_PATTERN
from shop.lisp.builtins import BUILTINS
from workstation.errors import RequestError, SetupError, UnknownDomainError
from workstation.problem import PlanRequest, Term, quoted

__all__ = ["DomainRegistry", "DomainEntry", "check_strictly", "TaskSignatures", "Structure", "LISP_OPERATORS",
           "default_domains_dir", "domain_names_in", "structure_in"]

log = logging.getLogger(__name__)

_DEFDOMAIN = re.compile(r"\(\s*defdomain\s+(?:\(\s*)?([^\s()]+)", re.IGNORECASE)
#: What may precede a task's name in a task list (see :mod:`workstation.problem`).
_TASK_PREFIXES = (":task", ":immediate")
_TASK_LISTS = (":ordered", ":unordered")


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
    """Names of the domains a Lisp file defines, in file order, lower case (text scan, no reader)."""
    text = _strip_comments(path.read_text(encoding="utf-8", errors="replace"))
    return [m.group(1).lower() for m in _DEFDOMAIN.finditer(text)]


#: A declaration line: ``;;; structured-arguments: (NAME POSITION ...) ...`` (or ``pattern-arguments:``).
_DECLARATION_LINE = r"^[ \t]*;+[ \t]*{}:(.*)$"

#: Names a list in a ``pattern-arguments`` value may not start with: Lisp's special operators and
#: the macros a form could run through, SHOP2's keywords that evaluate, and every function our
#: planner's Lisp defines (SBCL's driver checks the rest against its own image).
LISP_OPERATORS: frozenset[str] = frozenset(BUILTINS) | frozenset(name.upper() for name in """
    block catch eval-when flet function go if labels let let* load-time-value locally macrolet
    multiple-value-call multiple-value-prog1 progn progv quote return-from setq symbol-macrolet tagbody the
    throw unwind-protect lambda defun defmacro defvar defparameter defconstant setf psetf incf decf push pop
    loop do do* dolist dotimes cond case ecase typecase when unless and or prog1 prog2 handler-case
    handler-bind ignore-errors with-open-file with-output-to-string with-input-from-string destructuring-bind
    multiple-value-bind assert check-type declaim declare in-package defpackage defstruct defclass defmethod
    defgeneric time trace step call eval assign assign* sort-by enforce setof bagof funcall apply
    """.split())  # noqa: SIM905  (a word list reads better than 90 quoted strings)
_STRUCTURE_ITEM = re.compile(r"\(\s*(" + TASK_NAME_PATTERN.pattern + r")((?:\s+[0-9]{1,3})+)\s*\)")

#: Lower-case fact or task name -> the argument positions (from 1) that may hold a list.
Structure = Mapping[str, frozenset[int]]


def structure_in(path: Path, kind: str = "structured-arguments") -> Structure:
    """The ``structured-arguments`` (or ``pattern-arguments``) declarations of a domain file.

    A text scan; nothing is evaluated. A declaration that does not parse is
    left out, with a warning: an argument nobody managed to declare stays
    atoms only, the safe side.
    """
    found: dict[str, set[int]] = {}
    text = path.read_text(encoding="utf-8", errors="replace")
    pattern = re.compile(_DECLARATION_LINE.format(re.escape(kind)), re.IGNORECASE | re.MULTILINE)
    for line in pattern.finditer(text):
        body = line.group(1)
        items = list(_STRUCTURE_ITEM.finditer(body))
        rest = _STRUCTURE_ITEM.sub("", body).strip()
        if rest or not items:
            log.warning("%s: expected '; %s: (NAME POSITION ...) ...', found %r; "
                        "ignored (those arguments take symbols and numbers only)", path, kind, line.group(0).strip())
            continue
        for item in items:
            positions = {int(n) for n in item.group(2).split()}
            found.setdefault(item.group(1).lower(), set()).update(p for p in positions if p >= 1)
    return {name: frozenset(positions) for name, positions in found.items()}


def default_domains_dir() -> Path:
    """The domains that ship with the project: ``shop/domains``, else ours."""
    here = Path(__file__).resolve().parent
    shipped = here.parent / "shop" / "domains"
    if shipped.is_dir() and any(shipped.glob("*.lisp")):
        return shipped
    return here / "domains"


@dataclass(frozen=True)
class TaskSignatures:
    """The tasks one domain defines: lower-case name -> the argument counts its heads take.

    An empty set of counts means "any": a head written with ``&rest`` or a
    dotted tail takes a variable number of arguments.
    """

    methods: Mapping[str, frozenset[int]]
    operators: Mapping[str, frozenset[int]]

    def arities(self, name: str) -> frozenset[int] | None:
        found = self.methods.get(name)
        return found if found is not None else self.operators.get(name)

    def describe(self) -> str:
        compound = ", ".join(sorted(self.methods)) or "none"
        primitive = ", ".join(sorted(n for n in self.operators if not n.startswith("!!"))) or "none"
        return f"compound tasks: {compound}; primitive: {primitive}"


def _arities(heads: Iterable[tuple[object, ...] | shop.Dotted]) -> frozenset[int]:
    counts: set[int] = set()
    for head in heads:
        if isinstance(head, shop.Dotted) or any(
                isinstance(part, str) and part.upper() in ("&REST", "&OPTIONAL", ".") for part in head):
            return frozenset()  # variable arity: no count to check
        counts.add(len(head) - 1)
    return frozenset(counts)


def _signatures(domain: shop.Domain) -> TaskSignatures:
    methods = {name.lower(): _arities(m.head for m in ms) for name, ms in domain.methods.items()}
    operators = {name.lower(): _arities([op.head]) for name, op in domain.operators.items()}
    return TaskSignatures(methods=methods, operators=operators)


@dataclass(frozen=True)
class DomainEntry:
    """One registered domain: its name, the file that defines it, and its tasks when known."""

    name: str
    path: Path
    tasks: TaskSignatures | None = field(default=None, compare=False)
    structure: Structure = field(default_factory=dict, compare=False)
    """Where a request's facts and tasks may hold a list, given quoted (``structured-arguments``)."""
    patterns: Structure = field(default_factory=dict, compare=False)
    """Where they may hold an inert list, given as sent (``pattern-arguments``); elsewhere atoms only."""

    def admit(self, request: PlanRequest) -> PlanRequest:
        """``request`` as this domain may be given it: its tasks defined here, its data constants.

        Raises :class:`RequestError` for a task the domain does not define
        (:meth:`check_tasks`) and for a list where the domain declares no
        structure, naming the fact or task and the argument. A declared list
        comes back quoted (:func:`workstation.problem.quoted`).
        """
        self.check_tasks(request.tasks)
        if not _holds_lists(request.state) and not _holds_lists(request.tasks):
            return request
        where: list[str] = []
        state = tuple(self._admit_atom(fact, f"state fact {i}", where) for i, fact in enumerate(request.state, 1))
        tasks = tuple(self._admit_task(task, f"task {i}", where) for i, task in enumerate(request.tasks, 1))
        return replace(request, state=state, tasks=tasks, structured=tuple(where))

    def _admit_task(self, task: Term, what: str, where: list[str]) -> Term:
        if not isinstance(task, tuple) or not task:
            return task
        if task[0] in _TASK_LISTS:
            return (task[0],) + tuple(self._admit_task(t, what, where) for t in task[1:])
        prefix: tuple[Term, ...] = ()
        body = task
        while body and body[0] in _TASK_PREFIXES:
            prefix, body = prefix + (body[0],), body[1:]
        return prefix + self._admit_atom(body, what, where)

    def _admit_atom(self, atom: Term, what: str, where: list[str]) -> tuple[Term, ...]:
        assert isinstance(atom, tuple) and atom, "make_plan_request gives facts and tasks as non-empty tuples"
        if not any(isinstance(value, tuple) for value in atom):
            return atom  # the usual fact or task: atoms only, nothing to check or quote
        head = str(atom[0]).lower()
        quoted_here = self.structure.get(head, frozenset())
        patterns = self.patterns.get(head, frozenset())
        allowed = quoted_here | patterns
        out: list[Term] = [atom[0]]
        for position, value in enumerate(atom[1:], 1):
            if not isinstance(value, tuple):
                out.append(value)
                continue
            shown = _short(atom)
            if position in patterns and position not in quoted_here:
                runs = _operator_in(value)
                if runs is not None:
                    raise RequestError(
                        f"expected argument {position} of {what} {shown} to be data, found the list {_short(runs)}, "
                        f"which starts with {runs[0]}, a Lisp operator: SHOP2 could run it where domain "
                        f"{self.name} evaluates the argument")
                out.append(value)
                continue
            if position not in allowed:
                declared = ", ".join(str(p) for p in sorted(allowed))
                raise RequestError(
                    f"expected argument {position} of {what} {shown} to be a symbol or a number, found the list "
                    f"{_short(value)}: domain {self.name} declares "
                    + (f"only argument{'s' if len(allowed) > 1 else ''} {declared} of {head} as structured"
                       if allowed else f"no structured argument of {head}")
                    + ", and a list elsewhere could reach SHOP2 as Lisp to evaluate")
            where.append(f"argument {position} of {what} {shown}")
            out.append(quoted(value))
        return tuple(out)

    def check_tasks(self, tasks: Iterable[object]) -> None:
        """Raise :class:`RequestError` for the first task this domain cannot mean.

        ``tasks`` are validated task terms (:class:`workstation.problem.PlanRequest`),
        possibly nested in ``:ordered``/``:unordered`` lists and prefixed by
        ``:task``/``:immediate``.
        """
        if self.tasks is None:
            return
        for index, task in enumerate(tasks, 1):
            self._check(task, f"task {index}")

    def _check(self, task: object, what: str) -> None:
        assert self.tasks is not None
        if not isinstance(task, tuple) or not task:
            return  # make_plan_request has refused these already
        if task[0] in _TASK_LISTS:
            for inner in task[1:]:
                self._check(inner, what)
            return
        body = task
        while body and body[0] in _TASK_PREFIXES:
            body = body[1:]
        name = str(body[0]).lower()
        arities = self.tasks.arities(name)
        if arities is None:
            raise RequestError(f"expected {what} to be a task domain {self.name} defines "
                               f"({self.tasks.describe()}), found {name}")
        given = len(body) - 1
        if arities and given not in arities:
            wanted = " or ".join(str(n) for n in sorted(arities))
            raise RequestError(f"expected {what} ({name}) to have {wanted} argument{'s' if wanted != '1' else ''} "
                               f"as domain {self.name} defines it, found {given}")


def _holds_lists(atoms: tuple[Term, ...]) -> bool:
    """True if some fact or task of ``atoms`` has a list among its arguments (task lists looked into)."""
    for atom in atoms:
        if not isinstance(atom, tuple):
            continue
        if atom and atom[0] in _TASK_LISTS:
            if _holds_lists(atom[1:]):
                return True
        elif any(isinstance(value, tuple) for value in atom[1:]):
            return True
    return False


def _operator_in(term: Term) -> tuple[Term, ...] | None:
    """The first list in ``term`` (itself included) that starts with a Lisp operator's name, else None."""
    if not isinstance(term, tuple):
        return None
    if term and isinstance(term[0], str) and term[0].upper() in LISP_OPERATORS:
        return term
    for part in term:
        found = _operator_in(part)
        if found is not None:
            return found
    return None


def _short(term: Term, limit: int = 80) -> str:
    """A term as the robot wrote it, cut to ``limit`` characters, for a one-line reason."""

    def text(t: Term) -> str:
        return "(" + " ".join(text(x) for x in t) + ")" if isinstance(t, tuple) else t

    shown = text(term)
    return shown if len(shown) <= limit else shown[: limit - 4] + " ...)"


def _read_entries(path: Path) -> list[DomainEntry]:
    """The domains one file defines, with their tasks; names only if our reader cannot read it."""
    structure, patterns = structure_in(path), structure_in(path, "pattern-arguments")
    try:
        library = shop.read_library([path], check=False)
    except shop.ShopError as exc:
        log.warning("%s: registered by its defdomain names only, without the task check: %s", path, exc)
        return [DomainEntry(name, path, structure=structure, patterns=patterns) for name in domain_names_in(path)]
    return [DomainEntry(d.name.lower(), path, _signatures(d), structure, patterns) for d in library.domains.values()]


def check_strictly(paths: Iterable[Path], lisp_files: Iterable[Path] = ()) -> None:
    """Read every file of ``paths`` with our planner's static checks as errors (the workstation's ``--strict``).

    ``lisp_files`` are the companion files (``--lisp``) read before each.

    Raises :class:`SetupError` with the first finding (file, line and column).
    """
    for path in paths:
        try:
            shop.read_library([path], check=True, lisp_files=lisp_files)
        except shop.ShopError as exc:
            raise SetupError(f"expected domain file {path} to pass the static checks (--strict), found: {exc}") \
                from None


class DomainRegistry:
    """Domains found in one directory, re-read when the directory or one of its files changes.

    The check per lookup is a ``stat`` of the directory (a file added,
    removed or renamed into place) and of each registered file (edited in
    place); the directory is listed and files are read only when one changed.
    """

    def __init__(self, directory: Path | None = None) -> None:
        self.directory = (directory or default_domains_dir()).resolve()
        if not self.directory.is_dir():
            raise SetupError(f"expected a directory of .lisp domain files, found no directory {self.directory}")
        self._dir_stamp: int | None = None
        self._files: dict[Path, tuple[int, int]] = {}
        self._entries: dict[str, DomainEntry] = {}
        self._scan()

    @staticmethod
    def _file_stamp(path: Path) -> tuple[int, int]:
        st = os.stat(path)
        return st.st_mtime_ns, st.st_size

    def _stale(self) -> bool:
        try:
            if os.stat(self.directory).st_mtime_ns != self._dir_stamp:
                return True
            return any(self._file_stamp(p) != stamp for p, stamp in self._files.items())
        except OSError:
            return True

    def _scan(self) -> None:
        if self._dir_stamp is not None and not self._stale():
            return
        try:
            dir_stamp = os.stat(self.directory).st_mtime_ns
        except OSError as exc:
            raise SetupError(f"expected the domain directory {self.directory} to be readable, found: {exc}") from exc
        files: dict[Path, tuple[int, int]] = {}
        entries: dict[str, DomainEntry] = {}
        for path in sorted(self.directory.glob("*.lisp")):
            try:
                files[path] = self._file_stamp(path)
                found = _read_entries(path)
            except OSError as exc:
                log.warning("%s: not registered: %s", path, exc)
                continue
            for entry in found:
                entries.setdefault(entry.name, entry)
        self._entries, self._files, self._dir_stamp = entries, files, dir_stamp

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
