"""Binding files: how a planning domain's operators become Patterns of Behaviour, as data.

A plan step is a ground operator such as ``(!MOVE ROBOT1 NODE1 NODE6)``.
What the robot does for it depends only on what *kind* of operator it is:

* ``route``: drive from one node to another (a FOLLOW_LINE per track, with
  turns), as ``!move ?robot ?from ?to`` does in the forklift domain;
* ``pickup`` / ``putdown``: face the cargo place at the node, then PICKUP or
  PUTDOWN the box;
* ``noop``: nothing to drive (bookkeeping operators).

A binding file says which operator is which, and which argument plays which
part, so a domain whose operators are spelled differently needs no Python.
It also carries the domain's re-planning rule (``resume``), the one piece of
a domain's policy that is about task names.  One form per binding, written
in the domain's own s-expression syntax; a form may span lines; ``;``
starts a comment::

    (domain forklift)
    (route   (!move ?robot ?from ?to))
    (pickup  (!pickup ?robot ?block))
    (putdown (!putdown ?robot ?block ?place))
    (noop    (!!note ?robot))
    (resume  (unload ?robot ?block ?place) (goto ?robot ?place) (!putdown ?robot ?block ?place))

An operator pattern's arguments are variables; the *role* variables
``?robot ?from ?to ?block ?place`` say where the parts are, any other
variable is an argument the robot does not need.  A route needs ?robot,
?from and ?to; a pickup ?robot and ?block (and ?place, to check it); a
putdown ?robot and ?block (?place: where it must stand).  ``resume (TASK)
REPLACEMENT...`` says what to plan for instead of TASK when a re-plan finds
the task's ?block already in the robot's gripper.

The file is read with CLAMR's reader, so nothing in it is evaluated and
every symbol meets CLAMR's strict pattern; every fault is a
:class:`~robot.errors.BindingFileError` naming file, line and column.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

from clamr import DecodeError, Symbol, Value, decode_value, encode_value

from ..errors import BindingFileError, TranslationError, UnknownDomainError
from .terms import Atom, Step, format_atom

__all__ = [
    "Bindings",
    "OperatorBinding",
    "ResumeRule",
    "OperatorKind",
    "ROLES",
    "read_bindings",
    "load_bindings",
    "bundled_bindings",
    "bundled_domains",
]

OperatorKind = Literal["route", "pickup", "putdown", "noop"]

#: The parts of a step the robot needs, as variables of an operator pattern.
ROLES = ("robot", "from", "to", "block", "place")

#: Per kind: the roles it must have, and the roles it may have.
_REQUIRED: dict[str, tuple[str, ...]] = {
    "route": ("robot", "from", "to"),
    "pickup": ("robot", "block"),
    "putdown": ("robot", "block"),
    "noop": (),
}
_ALLOWED: dict[str, tuple[str, ...]] = {
    "route": ("robot", "from", "to"),
    "pickup": ("robot", "block", "place"),
    "putdown": ("robot", "block", "place"),
    "noop": ROLES,   # nothing is driven: only ?robot is checked, the rest mean nothing
}
_FORMS = ("domain", *_REQUIRED, "resume")
_SUFFIX = ".bindings"
_EXAMPLE = "(route (!move ?robot ?from ?to))"


@dataclass(frozen=True)
class OperatorBinding:
    """One operator of the domain and the kind of POBs it becomes."""

    kind: OperatorKind
    head: str                       # upper case, e.g. "!MOVE"
    params: tuple[str, ...]         # the pattern's variables without '?', upper case
    roles: Mapping[str, int]        # role -> index of its argument (0 is the first after the head)
    line: int

    @property
    def arity(self) -> int:
        return len(self.params)

    def shape(self) -> str:
        """The step's expected shape for messages: ``(!MOVE robot from to)``."""
        return format_atom((self.head, *(p.lower() for p in self.params)))

    def arg(self, step: Step, role: str) -> str | None:
        """The argument of ``step`` playing ``role`` (upper case), or None if the operator has none."""
        index = self.roles.get(role)
        return None if index is None else step[1 + index].upper()

    def need(self, step: Step, role: str) -> str:
        """The argument playing ``role``, which this kind of operator always has (see ``_REQUIRED``)."""
        value = self.arg(step, role)
        if value is None:
            raise TranslationError(f"{self.shape()} names no ?{role}")
        return value


@dataclass(frozen=True)
class ResumeRule:
    """``resume (TASK) REPLACEMENT...``: the task as it stands once its box is in the gripper."""

    task: Atom                       # head and variables (without '?'), upper case
    replacement: tuple[Atom, ...]    # atoms whose '?'-less variables come from ``task``
    line: int

    def apply(self, task: Atom, robot: str, holding: str) -> list[Atom] | None:
        """The replacement tasks when ``task`` matches with ?robot = robot and ?block = holding."""
        if task[0] != self.task[0] or len(task) != len(self.task):
            return None
        bound = dict(zip(self.task[1:], task[1:]))
        if bound.get("ROBOT") != robot or bound.get("BLOCK") != holding:
            return None
        return [tuple(bound.get(part[1:], part) if part.startswith("?") else part for part in atom)
                for atom in self.replacement]


@dataclass(frozen=True)
class Bindings:
    """A domain's binding file, read and checked."""

    domain: str                                  # upper case
    operators: Mapping[str, OperatorBinding]     # by upper-case head, in file order
    resume: tuple[ResumeRule, ...]
    source: str

    def kinds(self) -> str:
        """The bound operators for messages: ``!move, !pickup or !putdown``."""
        names = [head.lower() for head in self.operators]
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]

    def of(self, step: Step) -> OperatorBinding:
        """The binding of ``step``'s operator, its arity checked; TranslationError otherwise."""
        if not step:
            example = next(iter(self.operators.values()), None)
            shape = example.shape() if example is not None else "(!op ...)"
            raise TranslationError(f"expected a plan step such as {shape}, found ()")
        binding = self.operators.get(step[0].upper())
        if binding is None:
            raise TranslationError(f"expected a step of {self.kinds()}, found {format_atom(step)}")
        if len(step) - 1 != binding.arity:
            raise TranslationError(f"expected {binding.shape()}, found {format_atom(step)}")
        return binding

    def kind_of(self, step: Step) -> OperatorKind | None:
        """The kind of ``step``'s operator, or None when the file does not bind it."""
        binding = self.operators.get(step[0].upper()) if step else None
        return None if binding is None else binding.kind

    def resume_tasks(self, tasks: Sequence[Atom], robot: str, holding: str) -> list[Atom]:
        """``tasks`` rewritten by the resume rules for a robot holding ``holding``."""
        out: list[Atom] = []
        for task in tasks:
            for rule in self.resume:
                replaced = rule.apply(task, robot, holding)
                if replaced is not None:
                    out += replaced
                    break
            else:
                out.append(task)
        return out


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Form:
    value: Value
    line: int
    column: int


class _Reader:
    """Splits a file into forms, each with the line and column where it starts."""

    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source

    def error(self, line: int, column: int, message: str) -> BindingFileError:
        return BindingFileError(f"{self.source}:{line}:{column}: {message}")

    def forms(self) -> Iterable[_Form]:
        pending: list[tuple[int, str]] = []   # (line number, text) of an unfinished form
        depth = 0
        for number, raw in enumerate(self.text.splitlines(), start=1):
            code = raw.split(";", 1)[0]
            if not code.strip() and not pending:
                continue
            pending.append((number, code))
            depth += code.count("(") - code.count(")")
            if depth <= 0:
                yield self._decode(pending)
                pending, depth = [], 0
        if pending:
            first, text = pending[0]
            raise self.error(first, len(text) - len(text.lstrip()) + 1,
                             f"expected ')' to close this form, found the end of the file ({depth} left open)")

    def _decode(self, lines: list[tuple[int, str]]) -> _Form:
        joined = " ".join(text for _n, text in lines)
        lead = len(lines[0][1]) - len(lines[0][1].lstrip())
        try:
            value = decode_value(joined)
        except DecodeError as exc:
            # decode_value strips the leading blanks: its columns start after them.
            line, column = self._where(lines, (exc.column or 1) + lead)
            raise self.error(line, column, exc.reason) from None
        if not isinstance(value, tuple):
            raise self.error(lines[0][0], lead + 1, f"expected a binding such as {_EXAMPLE}, found {joined.strip()!r}")
        return _Form(value, lines[0][0], lead + 1)

    @staticmethod
    def _where(lines: list[tuple[int, str]], offset: int) -> tuple[int, int]:
        """Line and column of character ``offset`` (1-based) of the joined form."""
        for number, text in lines:
            if offset <= len(text):
                return number, max(1, offset)
            offset -= len(text) + 1
        return lines[-1][0], len(lines[-1][1]) + 1


def _name(value: Value) -> str | None:
    return value.upper if isinstance(value, Symbol) else None


def _show(value: Value) -> str:
    return encode_value(value)


class _Checker:
    def __init__(self, reader: _Reader) -> None:
        self.reader = reader
        self.domain: str | None = None
        self.operators: dict[str, OperatorBinding] = {}
        self.resume: list[ResumeRule] = []

    def fail(self, form: _Form, message: str) -> BindingFileError:
        return self.reader.error(form.line, form.column, message)

    def add(self, form: _Form) -> None:
        assert isinstance(form.value, tuple)
        head = _name(form.value[0]) if form.value else None
        if head is None or head.lower() not in _FORMS:
            found = _show(form.value[0]) if form.value else "()"
            raise self.fail(form, f"expected a binding starting with one of {', '.join(_FORMS)}, found {found}")
        kind = head.lower()
        args = form.value[1:]
        if kind == "domain":
            self._domain(form, args)
        elif kind == "resume":
            self._resume(form, args)
        else:
            self._operator(form, kind, args)  # type: ignore[arg-type]

    def _domain(self, form: _Form, args: tuple[Value, ...]) -> None:
        name = _name(args[0]) if len(args) == 1 else None
        if name is None or name.startswith("!") or name.startswith("?"):
            raise self.fail(form, f"expected (domain NAME), found {_show(form.value)}")
        if self.domain is not None:
            raise self.fail(form, f"expected one (domain ...) form, found a second one naming {name.lower()}")
        self.domain = name

    def _pattern(self, form: _Form, value: Value, what: str) -> tuple[str, tuple[str, ...]]:
        """(head, variables) of ``(head ?a ?b ...)``; the variables distinct."""
        if not isinstance(value, tuple) or not value or _name(value[0]) is None:
            raise self.fail(form, f"expected {what} such as (!move ?robot ?from ?to), found {_show(value)}")
        head = _name(value[0])
        assert head is not None
        params: list[str] = []
        for arg in value[1:]:
            name = _name(arg)
            if name is None or not name.startswith("?") or len(name) < 2:
                raise self.fail(form, f"expected the arguments of {_show(value)} to be variables like ?robot, "
                                      f"found {_show(arg)}")
            if name[1:] in params:
                raise self.fail(form, f"expected each variable once in {_show(value)}, found {name.lower()} twice")
            params.append(name[1:])
        return head, tuple(params)

    def _operator(self, form: _Form, kind: OperatorKind, args: tuple[Value, ...]) -> None:
        if len(args) != 1:
            raise self.fail(form, f"expected ({kind} (OPERATOR ?arg ...)), found {_show(form.value)}")
        head, params = self._pattern(form, args[0], "an operator pattern")
        if not head.startswith("!"):
            raise self.fail(form, f"expected an operator (its name starts with '!'), found {head.lower()}")
        roles = {p.lower(): i for i, p in enumerate(params) if p.lower() in ROLES}
        missing = [r for r in _REQUIRED[kind] if r not in roles]
        if missing:
            raise self.fail(form, f"expected a {kind} to name {' '.join('?' + r for r in _REQUIRED[kind])}; "
                                  f"{_show(args[0])} lacks {' '.join('?' + r for r in missing)}")
        stray = [r for r in roles if r not in _ALLOWED[kind]]
        if stray:
            raise self.fail(form, f"?{stray[0]} has no part in a {kind} (its roles: "
                                  f"{' '.join('?' + r for r in _ALLOWED[kind]) or 'none'})")
        earlier = self.operators.get(head)
        if earlier is not None:
            raise self.fail(form, f"{head.lower()} is bound twice: as a {earlier.kind} on line {earlier.line} "
                                  f"and as a {kind} here")
        self.operators[head] = OperatorBinding(kind, head, params, roles, form.line)

    def _resume(self, form: _Form, args: tuple[Value, ...]) -> None:
        if len(args) < 2:
            raise self.fail(form, "expected (resume (TASK ?robot ?block ...) REPLACEMENT ...), found "
                                  f"{_show(form.value)}")
        head, params = self._pattern(form, args[0], "a task pattern")
        for role in ("ROBOT", "BLOCK"):
            if role not in params:
                raise self.fail(form, f"expected the task pattern {_show(args[0])} to name ?{role.lower()}")
        replacement: list[Atom] = []
        for value in args[1:]:
            if not isinstance(value, tuple) or not value or _name(value[0]) is None:
                raise self.fail(form, f"expected a replacement task such as (goto ?robot ?place), found {_show(value)}")
            atom: list[str] = []
            for part in value:
                name = _name(part)
                if name is None:
                    raise self.fail(form, f"expected symbols and variables in {_show(value)}, found {_show(part)}")
                if name.startswith("?") and name[1:] not in params:
                    raise self.fail(form, f"{name.lower()} in {_show(value)} is not a variable of {_show(args[0])}")
                atom.append(name)
            replacement.append(tuple(atom))
        self.resume.append(ResumeRule((head, *params), tuple(replacement), form.line))


def read_bindings(text: str, source: str = "<bindings>", domain: str | None = None) -> Bindings:
    """Read and check a binding file's text; ``domain``, when given, must be the one it names."""
    reader = _Reader(text, source)
    checker = _Checker(reader)
    for form in reader.forms():
        checker.add(form)
    if checker.domain is None:
        raise BindingFileError(f"{source}:1:1: expected a (domain NAME) form, found none")
    if not checker.operators:
        raise BindingFileError(f"{source}:1:1: expected at least one operator binding such as {_EXAMPLE}, found none")
    if domain is not None and checker.domain != domain.upper():
        raise BindingFileError(
            f"{source}:1:1: expected the bindings of domain {domain.lower()}, found those of {checker.domain.lower()}"
        )
    return Bindings(checker.domain, dict(checker.operators), tuple(checker.resume), source)


def load_bindings(path: str | Path, domain: str | None = None) -> Bindings:
    """Read a binding file from disk (BindingFileError when it cannot be read)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BindingFileError(f"{p}: expected a readable UTF-8 binding file, found {exc}") from exc
    return read_bindings(text, str(p), domain)


def bundled_domains() -> list[str]:
    """The domains (lower case) with a binding file shipped in ``robot/lpl/bindings``."""
    folder = importlib.resources.files(__package__).joinpath("bindings")
    return sorted(entry.name[: -len(_SUFFIX)] for entry in folder.iterdir() if entry.name.endswith(_SUFFIX))


@lru_cache(maxsize=16)
def bundled_bindings(domain: str) -> Bindings:
    """The shipped binding file of ``domain`` (any case); UnknownDomainError when there is none."""
    name = domain.lower()
    if name not in bundled_domains():
        raise UnknownDomainError(
            f"expected a domain with a binding file among {bundled_domains()}, found {name!r} "
            f"(give its binding file with --bindings FILE)"
        )
    resource = importlib.resources.files(__package__).joinpath("bindings", name + _SUFFIX)
    return read_bindings(resource.read_text(encoding="utf-8"), f"robot/lpl/bindings/{name}{_SUFFIX}", name)
