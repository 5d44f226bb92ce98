"""Calls: of builtins (inlined when hot), of a program's functions, of local functions and values."""

from __future__ import annotations

import ast

from .. import ir
from ..builtins import BUILTINS
from ..errors import LispProgramError
from .core import Gen, PyFn, rule
from .inline import INLINE, INLINE_TEST, Inline
from .pyast import assign, call, expr, if_, is_simple, item, located, name, num, test_is

__all__: list[str] = []


def _inlined(table: dict[str, Inline], g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    """The builtin call as TABLE's inline code for it, or None where TABLE has none or its rule declines."""
    inline = table.get(node.name)
    return None if inline is None else inline(g, node, f)


@rule("val", ir.Call)
def val_call(g: Gen, node: ir.Call, f: PyFn) -> ast.expr:
    if node.builtin:
        e = _inlined(INLINE, g, node, f)
        if e is not None:
            return e
        args = g.args(node.args, f)
        if BUILTINS[node.name].needs_rt:
            return call(g.builtin_ref(node.name, "w"), name("_rt"), *args)
        return call(g.builtin_ref(node.name, "b"), *args)
    args = g.args(node.args, f)
    return call(g.names.function(node.name), *args)


@rule("eff", ir.Call)
def eff_call(g: Gen, node: ir.Call, f: PyFn) -> None:
    if node.builtin and node.name in ("(SETF AREF)", "(SETF SVREF)") and 3 <= len(node.args) <= 4:
        var = g.shadowed(node.args[0], f)
        if var is not None:
            _set_shadowed(g, node, var, f)
            return
    e = val_call(g, node, f)
    if not is_simple(e):
        f.emit(expr(e))


def _set_shadowed(g: Gen, node: ir.Call, var: ir.Var, f: PyFn) -> None:
    """``(setf (aref m i j) x)`` on an array whose storage is in locals: a plain store when in bounds."""
    v = var.py
    idx = [g.stable(e, f) for e in g.args(node.args[1:], f)]
    store = ast.Store()
    if len(idx) == 2:
        i, value = idx
        fast = assign(item(name(v + "a"), i, store), value)
        f.emit(if_(_nonnegative(i), [g.locate(fast, f.pos)],
                   [g.locate(expr(call("_aset1", name(v), i, value)), f.pos)]))
        return
    i, j, value = idx
    row = g.row_of(node, var)
    if row is not None:
        fast = assign(item(name(row), j, store), value)
        guard: ast.expr = _nonnegative(j)
    else:
        fast = assign(item(item(name(v + "b"), i), j, store), value)
        guard = _nonnegative(located(ast.BinOp, left=i, op=ast.BitOr(), right=j))
    f.emit(if_(guard, [g.locate(fast, f.pos)], [g.locate(expr(call("_aset2", name(v), i, j, value)), f.pos)]))


def _nonnegative(e: ast.expr) -> ast.expr:
    return located(ast.Compare, left=e, ops=[ast.GtE()], comparators=[num(0)])


@rule("test", ir.Call)
def test_call(g: Gen, node: ir.Call, f: PyFn) -> ast.expr:
    if node.builtin:
        e = _inlined(INLINE_TEST, g, node, f)
        if e is not None:
            return e
    return located(ast.Compare, left=g.named(g.val(node, f), f), ops=[ast.IsNot()], comparators=[name("NIL")])


@rule("val", ir.LCall)
def val_lcall(g: Gen, node: ir.LCall, f: PyFn) -> ast.expr:
    return call(g.var_ref(node.var), *g.args(node.args, f))


@rule("val", ir.FCall)
def val_fcall(g: Gen, node: ir.FCall, f: PyFn) -> ast.expr:
    fn = node.fn
    if isinstance(fn, ir.FRef) and not node.spread:
        return val_call(g, ir.Call(fn.name, node.args, fn.builtin), f)
    head: ast.expr
    if isinstance(fn, ir.FRef):
        head = _function_name(g, fn)
        args = g.args(node.args, f)
    else:
        exprs = g.args([fn, *node.args], f)
        e = g.stable(exprs[0], f)
        head = located(ast.IfExp, test=test_is(call("_type", e), name("_FT")), body=e, orelse=call("_fn", e))
        args = exprs[1:]
    if node.spread:
        if not args:
            raise LispProgramError("apply: expected a list of arguments")
        return call(head, *args[:-1], located(ast.Starred, value=call("_items", args[-1]), ctx=ast.Load()))
    return call(head, *args)


def _function_name(g: Gen, node: ir.FRef) -> ast.expr:
    if node.builtin:
        return name(g.builtin_ref(node.name, "b"))
    return name(g.names.function(node.name))


@rule("val", ir.FRef)
def val_fref(g: Gen, node: ir.FRef, f: PyFn) -> ast.expr:
    return _function_name(g, node)
