"""Small builders for the Python ``ast`` nodes the code generator makes.

Every name the generated code can reach is one of these nodes, made by the
generator: the tree, not a text, decides what reaches ``compile``.
"""

from __future__ import annotations

import ast
import threading
from collections.abc import Sequence
from typing import Any, TypedDict, TypeVar

__all__ = [
    "located", "HERE", "Location",
    "LOAD", "STORE", "name", "store", "num", "call", "attr", "item", "assign", "expr", "test_is", "test_is_not",
    "if_", "if_exp", "not_", "tuple_", "starts_lower", "is_stable", "is_simple", "is_int_literal", "is_true",
    "is_bool",
]

LOAD = ast.Load()
STORE = ast.Store()



class Location(TypedDict):
    """Where a node is: the line standing for its Lisp form (columns are not used)."""

    lineno: int
    col_offset: int
    end_lineno: int
    end_col_offset: int


N = TypeVar("N", bound=ast.AST)


class _Here(threading.local):
    """Where the nodes being built come from: the line of the Lisp form being compiled.

    Per thread, as two programs may be compiled at once.
    """

    loc: Location = {"lineno": 1, "col_offset": 0, "end_lineno": 1, "end_col_offset": 0}


HERE = _Here()
_IS, _IS_NOT, _NOT = ast.Is(), ast.IsNot(), ast.Not()


def _at(node: N) -> N:
    """NODE, put at the current line.

    Fields are given by position and the location set afterwards: about
    twice as fast as keywords, which matters as a chunk is thousands of nodes.
    """
    loc = HERE.loc
    node.lineno = loc["lineno"]  # type: ignore[attr-defined]  # every node given here has a location
    node.col_offset = loc["col_offset"]  # type: ignore[attr-defined]
    node.end_lineno = loc["end_lineno"]  # type: ignore[attr-defined]
    node.end_col_offset = loc["end_col_offset"]  # type: ignore[attr-defined]
    return node


def located(cls: type[N], *args: Any, **fields: Any) -> N:
    """A CLS node at the line of the form being compiled (see :class:`_Here`)."""
    return _at(cls(*args, **fields))


def name(ident: str) -> ast.Name:
    return _at(ast.Name(ident, LOAD))


def store(ident: str) -> ast.Name:
    return _at(ast.Name(ident, STORE))


def num(value: int | bool | str | None) -> ast.Constant:
    """A literal: an integer, a boolean, None, or one of the generator's own name strings."""
    return _at(ast.Constant(value))


def call(fn: str | ast.expr, *args: ast.expr) -> ast.Call:
    func = name(fn) if isinstance(fn, str) else fn
    return _at(ast.Call(func, list(args), []))


def attr(value: ast.expr, field: str, ctx: ast.expr_context = LOAD) -> ast.Attribute:
    return _at(ast.Attribute(value, field, ctx))


def item(value: ast.expr, index: ast.expr, ctx: ast.expr_context = LOAD) -> ast.Subscript:
    return _at(ast.Subscript(value, index, ctx))


def assign(target: str | ast.expr, value: ast.expr) -> ast.Assign:
    t = store(target) if isinstance(target, str) else target
    return ast.Assign(targets=[t], value=value)


def expr(value: ast.expr) -> ast.Expr:
    return ast.Expr(value=value)


def test_is(a: ast.expr, b: ast.expr) -> ast.Compare:
    return _at(ast.Compare(a, [_IS], [b]))


def test_is_not(a: ast.expr, b: ast.expr) -> ast.Compare:
    return _at(ast.Compare(a, [_IS_NOT], [b]))


def if_(test: ast.expr, body: list[ast.stmt] | None = None, orelse: list[ast.stmt] | None = None) -> ast.If:
    return ast.If(test=test, body=body if body is not None else [], orelse=orelse if orelse is not None else [])


def if_exp(test: ast.expr, body: ast.expr, orelse: ast.expr) -> ast.IfExp:
    return _at(ast.IfExp(test, body, orelse))


def not_(value: ast.expr) -> ast.UnaryOp:
    return _at(ast.UnaryOp(_NOT, value))


def tuple_(elts: Sequence[ast.expr], ctx: ast.expr_context = LOAD) -> ast.Tuple:
    return _at(ast.Tuple(list(elts), ctx))


def _generated(ident: str) -> bool:
    """A name the generator made for a local, global, temporary or constant: a letter, then digits."""
    return "a" <= ident[:1] <= "z" and ident[1:].isdigit()


def is_int_literal(e: ast.expr) -> bool:
    """An integer literal (Python refuses ``3 is x``, so tests of one go through a temporary)."""
    return isinstance(e, ast.Constant) and type(e.value) is int


def is_stable(e: ast.expr) -> bool:
    """E cannot change while other code runs: a literal, NIL, T or a constant of the table."""
    if isinstance(e, ast.Constant):
        return True
    if isinstance(e, ast.Name):
        i = e.id
        return i in ("NIL", "T") or (i[:1] == "k" and i[1:].isdigit())
    return False


def is_simple(e: ast.expr) -> bool:
    """E may be read twice at no cost and has no effect: a stable value or a generated name."""
    return is_stable(e) or (isinstance(e, ast.Name) and _generated(e.id))


def is_true(e: ast.expr) -> bool:
    return isinstance(e, ast.Constant) and e.value is True


def is_bool(e: ast.expr) -> bool:
    return isinstance(e, ast.Constant) and type(e.value) is bool


def starts_lower(e: ast.expr) -> bool:
    """E is led by a generated name (a variable, or a call or index of one): maybe a cons, worth testing."""
    while True:
        if isinstance(e, ast.Name):
            return "a" <= e.id[:1] <= "z"
        if isinstance(e, ast.Call):
            e = e.func
        elif isinstance(e, (ast.Subscript, ast.Attribute)):
            e = e.value
        else:
            return False
