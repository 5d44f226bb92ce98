"""Symbols and keywords, and the strict pattern every symbol must match.

A CLAMR symbol is a Lisp symbol without any of the Lisp reader's tricks: no
package prefixes, no ``|escapes|``, no ``#`` dispatch, no quotes, commas or
semicolons.  The pattern is deliberately narrow because the workstation
pastes received symbols into a Lisp file that SHOP2 reads; a symbol that
matches can never change what that file means.

Symbols compare case-insensitively (the Lisp reader upcases), but keep the
spelling they were built with so that encoding reproduces it exactly.

This module owns the one rule for a name in the robot's world, used by the
robot (``robot/lpl/terms.py``), the workstation's problem writer
(``workstation/problem.py``) and its plan reader
(``workstation/backends/shop_run.py``): :data:`NAME_PATTERN`, a letter then
letters, digits, ``_`` and ``-``, at most :data:`MAX_SYMBOL_CHARS`
characters. No ``.``: a lone dot is Lisp's dotted-pair marker, the paper's
example has none, and CLAMR never carried one. A task name may add SHOP2's
``!``/``!!`` (:data:`TASK_NAME_PATTERN`); the wire also admits ``?``
variables and the arithmetic operators (:data:`SYMBOL_PATTERN`), which the
workstation refuses in a request's data.
"""

from __future__ import annotations

import re
from typing import Final

from .errors import ValidationError

__all__ = [
    "SYMBOL_PATTERN",
    "NAME_PATTERN",
    "TASK_NAME_PATTERN",
    "KEYWORD_PATTERN",
    "MAX_SYMBOL_CHARS",
    "OPERATOR_SYMBOLS",
    "Symbol",
    "Keyword",
    "is_valid_symbol",
    "is_valid_name",
    "is_valid_task_name",
    "is_canonical_symbol",
    "check_symbol",
    "is_valid_keyword",
]

#: Longest symbol or keyword name accepted, in characters.
MAX_SYMBOL_CHARS: Final = 128

#: Arithmetic and comparison operators allowed as bare symbols (for
#: conditions such as ``(< battery 20)``).
OPERATOR_SYMBOLS: Final = frozenset({"+", "-", "*", "/", "<", ">", "=", "<=", ">=", "/="})

_NAME = rf"[A-Za-z][A-Za-z0-9_-]{{0,{MAX_SYMBOL_CHARS - 1}}}"

#: A name in the robot's world (a robot, place, box, predicate, domain or
#: problem): a letter, then letters, digits, ``_`` and ``-``, at most
#: :data:`MAX_SYMBOL_CHARS` characters.  Anchored; use with ``fullmatch``.
NAME_PATTERN: Final = re.compile(_NAME)

#: A task's name: a name, or SHOP2's ``!`` (operator) or ``!!`` (internal operator) before one.
TASK_NAME_PATTERN: Final = re.compile(r"!{0,2}" + _NAME)

#: The strict symbol pattern: an optional ``!``, ``!!`` (SHOP2 operators) or
#: ``?`` (variables) prefix, a letter, then letters, digits, ``_`` and ``-``;
#: or one of :data:`OPERATOR_SYMBOLS`.  Anchored; use with ``fullmatch``.
SYMBOL_PATTERN: Final = re.compile(
    r"(?:(?:!!?|\?)?" + _NAME + r"|\+|-|\*|/|<=|>=|/=|<|>|=)"
)

#: A keyword: a colon, then a letter, then letters, digits, ``_`` and ``-``.
KEYWORD_PATTERN: Final = re.compile(":" + _NAME)


def is_valid_symbol(text: str) -> bool:
    """Whether ``text`` matches :data:`SYMBOL_PATTERN` exactly."""
    return isinstance(text, str) and SYMBOL_PATTERN.fullmatch(text) is not None


def is_valid_name(text: str) -> bool:
    """Whether ``text`` is a name of the robot's world (:data:`NAME_PATTERN`): no prefix, no operator."""
    return isinstance(text, str) and NAME_PATTERN.fullmatch(text) is not None


def is_valid_task_name(text: str) -> bool:
    """Whether ``text`` names a task (:data:`TASK_NAME_PATTERN`)."""
    return isinstance(text, str) and TASK_NAME_PATTERN.fullmatch(text) is not None


def is_canonical_symbol(text: str) -> bool:
    """Whether ``text`` is a valid symbol spelled as SHOP2 prints it (upper case).

    Such a symbol prints, reads back and travels over CLAMR unchanged, so a
    plan made of them needs no Lisp reader on its way to the robot.
    """
    return is_valid_symbol(text) and text == text.upper()


def check_symbol(text: str) -> str:
    """Return ``text`` unchanged if it is a safe CLAMR symbol, else raise.

    This is the check the workstation runs on every symbol before it goes
    into a Lisp file.  Raises :class:`~clamr.ValidationError` saying what was
    expected and what was found.
    """
    if not isinstance(text, str):
        raise ValidationError(f"expected a symbol name (str), found {type(text).__name__} {text!r}")
    if SYMBOL_PATTERN.fullmatch(text) is None:
        raise ValidationError(
            f"expected a symbol (optional '!', '!!' or '?', a letter, then letters, digits, "
            f"'_' or '-', at most {MAX_SYMBOL_CHARS} characters; or an operator), found {text[:80]!r}"
        )
    return text


def is_valid_keyword(text: str) -> bool:
    """Whether ``text`` (with its leading colon) is a valid keyword."""
    return isinstance(text, str) and KEYWORD_PATTERN.fullmatch(text) is not None


class Symbol:
    """An immutable, validated CLAMR symbol such as ``robot1`` or ``!move``.

    ``Symbol("robot1") == Symbol("ROBOT1")`` (case-insensitive, as in Lisp);
    ``str(symbol)`` is the spelling it was built with and ``symbol.upper`` the
    canonical upper-case name SHOP2 prints.  A symbol never equals a ``str``:
    strings and symbols are different things on the wire.
    """

    __slots__ = ("name", "upper")
    name: str
    upper: str

    def __init__(self, name: str) -> None:
        check_symbol(name)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "upper", name.upper())

    @classmethod
    def _trusted(cls, name: str) -> Symbol:
        """Build without re-validating (the decoder already matched the pattern)."""
        self = object.__new__(cls)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "upper", name.upper())
        return self

    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError("Symbol is immutable")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Symbol is immutable")

    def __eq__(self, other: object) -> bool:
        if type(other) is Symbol:
            return self.upper == other.upper
        return NotImplemented

    def __hash__(self) -> int:
        return hash(("Symbol", self.upper))

    def __repr__(self) -> str:
        return f"Symbol({self.name!r})"

    def __str__(self) -> str:
        return self.name

    def __reduce__(self) -> tuple[type[Symbol], tuple[str]]:
        return (Symbol, (self.name,))

    def is_(self, name: str) -> bool:
        """Case-insensitive comparison with a plain name: ``action.is_("plan")``."""
        return self.upper == name.upper()


class Keyword:
    """An immutable keyword value such as ``:ordered`` (without the colon in ``name``).

    Keywords as *parameter names* are plain lower-case ``str`` keys of
    :class:`clamr.Params`; this type is for keywords that appear as values,
    e.g. SHOP2's ``(:ordered (a) (b))`` in a task list.
    """

    __slots__ = ("name", "upper")
    name: str
    upper: str

    def __init__(self, name: str) -> None:
        if name.startswith(":"):
            name = name[1:]
        if not is_valid_keyword(":" + name):
            raise ValidationError(
                f"expected a keyword name (a letter, then letters, digits, '_' or '-'), found {name[:80]!r}"
            )
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "upper", name.upper())

    @classmethod
    def _trusted(cls, name: str) -> Keyword:
        self = object.__new__(cls)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "upper", name.upper())
        return self

    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError("Keyword is immutable")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Keyword is immutable")

    def __eq__(self, other: object) -> bool:
        if type(other) is Keyword:
            return self.upper == other.upper
        return NotImplemented

    def __hash__(self) -> int:
        return hash(("Keyword", self.upper))

    def __repr__(self) -> str:
        return f"Keyword({self.name!r})"

    def __str__(self) -> str:
        return ":" + self.name

    def __reduce__(self) -> tuple[type[Keyword], tuple[str]]:
        return (Keyword, (self.name,))
