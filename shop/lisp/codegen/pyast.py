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


def located(cls: type[N], *args: Any, **fields: Any) -> N:
    """A CLS node at the line of the form being compiled (see :class:`_Here`)."""
    return cls(*args, **fields, **HERE.loc)  # type: ignore[misc]  # every node class it is given has a location


def name(ident: str) -> ast.Name:
    return ast.Name(id=ident, ctx=LOAD, **HERE.loc)


def store(ident: str) -> ast.Name:
    return ast.Name(id=ident, ctx=STORE, **HERE.loc)


def num(value: int | bool | str | None) -> ast.Constant:
    """A literal: an integer, a boolean, None, or one of the generator's own name strings."""
    return ast.Constant(**HERE.loc, value=value)


def call(fn: str | ast.expr, *args: ast.expr) -> ast.Call:
    func = name(fn) if isinstance(fn, str) else fn
    return ast.Call(**HERE.loc, func=func, args=list(args), keywords=[])


def attr(value: ast.expr, field: str, ctx: ast.expr_context = LOAD) -> ast.Attribute:
    return ast.Attribute(**HERE.loc, value=value, attr=field, ctx=ctx)


def item(value: ast.expr, index: ast.expr, ctx: ast.expr_context = LOAD) -> ast.Subscript:
    return ast.Subscript(**HERE.loc, value=value, slice=index, ctx=ctx)


def assign(target: str | ast.expr, value: ast.expr) -> ast.Assign:
    t = store(target) if isinstance(target, str) else target
    return ast.Assign(targets=[t], value=value)


def expr(value: ast.expr) -> ast.Expr:
    return ast.Expr(value=value)


def test_is(a: ast.expr, b: ast.expr) -> ast.Compare:
    return ast.Compare(**HERE.loc, left=a, ops=[_IS], comparators=[b])


def test_is_not(a: ast.expr, b: ast.expr) -> ast.Compare:
    return ast.Compare(**HERE.loc, left=a, ops=[_IS_NOT], comparators=[b])


def if_(test: ast.expr, body: list[ast.stmt] | None = None, orelse: list[ast.stmt] | None = None) -> ast.If:
    return ast.If(test=test, body=body if body is not None else [], orelse=orelse if orelse is not None else [])


def if_exp(test: ast.expr, body: ast.expr, orelse: ast.expr) -> ast.IfExp:
    return ast.IfExp(**HERE.loc, test=test, body=body, orelse=orelse)


def not_(value: ast.expr) -> ast.UnaryOp:
    return ast.UnaryOp(**HERE.loc, op=_NOT, operand=value)


def tuple_(elts: Sequence[ast.expr], ctx: ast.expr_context = LOAD) -> ast.Tuple:
    return ast.Tuple(**HERE.loc, elts=list(elts), ctx=ctx)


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
