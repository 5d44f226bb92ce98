"""``let``/``let*``, and the multiple-value forms that bind like them.

A binding of a special variable saves the global's value, sets it and
restores it in a ``finally``; lexical variables are Python locals (in a
one-element list when a closure assigns them).
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import Any

from .. import ir
from .core import Gen, PyFn, rule
from .pyast import assign, call, expr, if_, is_simple, is_stable, item, name, num, store, test_is, tuple_

__all__ = ["let_open", "let_close", "Special"]

Special = tuple[str, str, ast.Try]  # a special variable's global, the temporary saving it, its try


def let_open(g: Gen, node: ir.Let, f: PyFn) -> list[Special]:
    """Bind NODE's variables; return the special variables to restore."""
    specials: list[Special] = []
    pending: list[tuple[str, ast.expr]] = []
    for target, init in node.binds:
        e = g.val(init, f)
        if isinstance(target, ir.Var):
            g.bind_var(target, e, f)
            continue
        glob = g.names.global_var(target)
        f.globals.add(glob)
        if node.sequential:
            specials.append(_bind_special(f, glob, e))
        else:
            pending.append((glob, g.stable(e, f) if not is_stable(e) else e))
    for glob, value in pending:
        specials.append(_bind_special(f, glob, value))
    return specials


def _bind_special(f: PyFn, glob: str, value: ast.expr) -> Special:
    saved = f.tmp()
    f.emit(assign(saved, call(ast.Attribute(value=name("_G"), attr="get", ctx=ast.Load()), num(glob), name("_U"))))
    f.emit(assign(glob, value))
    guard = ast.Try(body=[], handlers=[], orelse=[], finalbody=[])
    f.emit(guard)
    f.push(guard.body)
    return glob, saved, guard


def let_close(g: Gen, specials: list[Special], f: PyFn) -> None:
    for glob, saved, guard in reversed(specials):
        f.pop()
        with f.into(guard.finalbody):
            unbound = call(ast.Attribute(value=name("_G"), attr="pop", ctx=ast.Load()), num(glob), num(None))
            f.emit(if_(test_is(name(saved), name("_U")), [g.locate(expr(unbound), f.pos)],
                       [g.locate(assign(glob, name(saved)), f.pos)]))


def _let(g: Gen, node: ir.Let, f: PyFn, body: Callable[[ir.Node], Any]) -> Any:
    specials = let_open(g, node, f)
    result = body(node.body)
    let_close(g, specials, f)
    return result


def _has_specials(node: ir.Let) -> bool:
    return any(not isinstance(t, ir.Var) for t, _ in node.binds)


@rule("val", ir.Let)
def val_let(g: Gen, node: ir.Let, f: PyFn) -> ast.expr:
    if _has_specials(node):
        t = f.tmp()
        assign_let(g, node, f, t)
        return name(t)
    return _let(g, node, f, lambda b: g.val(b, f))  # type: ignore[no-any-return]


@rule("test", ir.Let)
def test_let(g: Gen, node: ir.Let, f: PyFn) -> ast.expr:
    if _has_specials(node):
        t = f.tmp()
        _let(g, node, f, lambda b: f.emit(assign(t, g.test(b, f))))
        return name(t)
    return _let(g, node, f, lambda b: g.test(b, f))  # type: ignore[no-any-return]


@rule("assign", ir.Let)
def assign_let(g: Gen, node: ir.Let, f: PyFn, target: str) -> None:
    _let(g, node, f, lambda b: g.assign(b, f, target))


@rule("eff", ir.Let)
def eff_let(g: Gen, node: ir.Let, f: PyFn) -> None:
    _let(g, node, f, lambda b: g.eff(b, f))


@rule("ret", ir.Let)
def ret_let(g: Gen, node: ir.Let, f: PyFn) -> None:
    _let(g, node, f, lambda b: g.ret(b, f))


# -- multiple values ---------------------------------------------------------------------------------
@rule("val", ir.Values)
def val_values(g: Gen, node: ir.Values, f: PyFn) -> ast.expr:
    if not node.args:
        return name("NIL")
    args = g.args(node.args, f)
    if len(args) == 1:
        return args[0]
    return item(tuple_(args), num(0))


@rule("assign", ir.MVBind)
def assign_mvbind(g: Gen, node: ir.MVBind, f: PyFn, target: str) -> None:
    _mvbind(g, node, f, lambda: g.assign(node.body, f, target))


@rule("ret", ir.MVBind)
def ret_mvbind(g: Gen, node: ir.MVBind, f: PyFn) -> None:
    _mvbind(g, node, f, lambda: g.ret(node.body, f))


def _mvbind(g: Gen, node: ir.MVBind, f: PyFn, body: Callable[[], None]) -> None:
    values = g.mvval(node.form, f)
    temps = [f.tmp() for _ in node.vars]
    if temps:
        f.emit(assign(tuple_([store(t) for t in temps], ast.Store()), call("_mvpad", values, num(len(temps)))))
    elif not is_simple(values):
        f.emit(expr(values))
    let = ir.Let([(v, _Raw(name(t))) for v, t in zip(node.vars, temps)], _Body(body), False)
    _let(g, let, f, lambda b: b.run())  # type: ignore[attr-defined]


@rule("val", ir.MVList)
def val_mvlist(g: Gen, node: ir.MVList, f: PyFn) -> ast.expr:
    return call("_tolist", g.mvval(node.form, f))


class _Raw(ir.Node):
    """An expression already generated (internal)."""

    def __init__(self, code: ast.expr) -> None:
        self.code = code
        self.pos = None


class _Body(ir.Node):
    """Statements generated by a callback, in the place of a body (internal)."""

    def __init__(self, run: Callable[[], None]) -> None:
        self.run = run
        self.pos = None


@rule("val", _Raw)
def val_raw(g: Gen, node: _Raw, f: PyFn) -> ast.expr:
    return node.code
