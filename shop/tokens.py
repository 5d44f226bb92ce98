"""The tokens of Lisp text, shared by the data reader and the program reader.

:mod:`shop.reader` reads SHOP2 data (domains, problems, plans);
:mod:`shop.lisp.reader` reads Lisp programs.  Both split text with one
regular expression whose alternatives come from the table below: the
tokens they share (whitespace, comments, parentheses, strings, quotes,
``#'``, ``#+``/``#-``, an unterminated ``|``) and the few a program has and
data does not (characters with names, vectors, radix integers, ``#:``,
other ``#`` dispatches, backslash escapes in symbols).  A match's
``lastgroup`` is the token's kind.  Also shared: skipping a nested
``#| ... |#`` comment, and the features ``#+``/``#-`` test (SBCL's, as the
files are written for it).
"""

from __future__ import annotations

import re
from typing import Any

__all__ = ["DATA_TOKEN", "PROGRAM_TOKEN", "skip_block_comment", "feature_true", "FEATURES"]

_COMMON_FIRST = [
    ("ws", r"\s+"),
    ("comment", r";[^\n]*"),
    ("block", r"\#\|"),
    ("open", r"\("),
    ("close", r"\)"),
    ("string", r'"(?:[^"\\]|\\.)*"'),
    ("badstring", r'"'),
    ("quote", r"'"),
    ("bquote", r"`"),
    ("unquote", r",@?"),
    ("function", r"\#'"),
]

_DATA = [
    ("feature", r"\#[+-]"),
    ("char", r"\#\\(?:[A-Za-z]+|.)"),
    ("atom", r"""(?:[^\s()"';`,|]|\|[^|]*\|)+"""),
]

_PROGRAM = [
    ("vector", r"\#\("),
    ("char", r"""\#\\(?P<c1>.)(?P<c2>[^\s()"';`,]*)"""),
    ("feature", r"\#[+-]"),
    ("radix", r"""\#(?:[xXbBoO]|\d+[rR])(?=[^\s()"';`,])"""),
    ("uninterned", r"""\#:(?=[^\s()"';`,])"""),
    ("sharp", r"\#.?"),
    ("atom", r"""(?:[^\s()"';`,|\\]|\|[^|]*\||\\.)+"""),
]

_COMMON_LAST = [("bar", r"\|")]


def _compile(dialect: list[tuple[str, str]]) -> re.Pattern[str]:
    alternatives = _COMMON_FIRST + dialect + _COMMON_LAST
    return re.compile("|".join(f"(?P<{kind}>{pattern})" for kind, pattern in alternatives), re.DOTALL)


DATA_TOKEN = _compile(_DATA)
"""The tokens of SHOP2 data: ``#\\x`` is a one-letter string, other ``#`` text is part of an atom."""

PROGRAM_TOKEN = _compile(_PROGRAM)
"""The tokens of a Lisp program."""


def skip_block_comment(text: str, start: int) -> int:
    """The offset after the ``#| ... |#`` comment opened at START (they nest), or -1 if it never ends."""
    depth, i = 1, start + 2
    while depth:
        j = text.find("|#", i)
        k = text.find("#|", i)
        if j < 0:
            return -1
        if 0 <= k < j:
            depth, i = depth + 1, k + 2
        else:
            depth, i = depth - 1, j + 2
    return i


FEATURES = frozenset({"SBCL", "COMMON-LISP", "ANSI-CL", "X86-64", "64-BIT", "UNIX", "LINUX", "ASDF", "ASDF3",
                      "SHOP2", "IEEE-FLOATING-POINT", "LITTLE-ENDIAN", "SB-UNICODE"})
"""The features of the SBCL the files are written for."""


def feature_true(expr: Any) -> bool:
    """Whether the feature expression after ``#+`` (a symbol, or and/or/not of them) holds."""
    if isinstance(expr, str):
        return expr.lstrip(":") in FEATURES
    if isinstance(expr, tuple) and expr and isinstance(expr[0], str):
        op = expr[0].lstrip(":")
        if op == "AND":
            return all(feature_true(e) for e in expr[1:])
        if op == "OR":
            return any(feature_true(e) for e in expr[1:])
        if op == "NOT" and len(expr) == 2:
            return not feature_true(expr[1])
    return False
