"""``if``, ``progn``, ``and`` and ``or``: choosing and sequencing.

In a value or test context a form whose branches carry no statements stays
one expression (``a if c else b``, ``a and b``); otherwise its branches
become statements storing into a temporary.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

from .. import ir
from ..values import NIL
from .core import Gen, PyFn, Result, rule
from .pyast import assign, expr, if_, if_exp, is_bool, is_true, located, name, not_, num, test_is, test_is_not

__all__: list[str] = []

Kind = Callable[[ir.Node, PyFn], ast.expr]


# -- if ----------------------------------------------------------------------------------------------
def _if_value(g: Gen, node: ir.If, f: PyFn, kind: Kind) -> ast.expr:
    cond = g.test(node.test, f)
    a = f.capture(lambda: kind(node.then, f))
    b = f.capture(lambda: kind(node.else_, f))
    if not a.stmts and not b.stmts:
        if is_true(cond):
            return a.expr
        return if_exp(cond, a.expr, b.expr)
    t = f.tmp()
    f.emit(if_(cond, a.stmts + [g.locate(assign(t, a.expr), f.pos)], b.stmts + [g.locate(assign(t, b.expr), f.pos)]))
    return name(t)


@rule("val", ir.If)
def val_if(g: Gen, node: ir.If, f: PyFn) -> ast.expr:
    return _if_value(g, node, f, g.val)


@rule("test", ir.If)
def test_if(g: Gen, node: ir.If, f: PyFn) -> ast.expr:
    return _if_value(g, node, f, g.test)


def _if_statement(g: Gen, node: ir.If, f: PyFn, cond: ast.expr, branch: Callable[[ir.Node], None]) -> None:
    """``if``/``elif``/``else`` statements, running BRANCH for each arm."""
    top = if_(cond)
    f.emit(top)
    with f.into(top.body):
        branch(node.then)
    last = top
    rest = node.else_
    while isinstance(rest, ir.If):
        c = f.capture(lambda r=rest: g.test(r.test, f))  # type: ignore[misc]
        if c.stmts:
            break
        arm = g.locate(if_(c.expr), f.pos)
        last.orelse = [arm]
        with f.into(arm.body):
            branch(rest.then)
        last = arm
        rest = rest.else_
    with f.into(last.orelse):
        branch(rest)


@rule("assign", ir.If)
def assign_if(g: Gen, node: ir.If, f: PyFn, target: str) -> None:
    _if_statement(g, node, f, g.test(node.test, f), lambda n: g.assign(n, f, target))


@rule("eff", ir.If)
def eff_if(g: Gen, node: ir.If, f: PyFn) -> None:
    cond = g.test(node.test, f)
    then_nil = isinstance(node.then, ir.Const)
    else_nil = isinstance(node.else_, ir.Const)
    if then_nil and else_nil:
        if not is_bool(cond):
            f.emit(expr(cond))
        return
    if else_nil:
        arm = if_(cond)
        f.emit(arm)
        with f.into(arm.body):
            g.eff(node.then, f)
        return
    if then_nil:
        arm = if_(not_(cond))
        f.emit(arm)
        with f.into(arm.body):
            g.eff(node.else_, f)
        return
    _if_statement(g, node, f, cond, lambda n: g.eff(n, f))


@rule("ret", ir.If)
def ret_if(g: Gen, node: ir.If, f: PyFn) -> None:
    _if_statement(g, node, f, g.test(node.test, f), lambda n: g.ret(n, f))


# -- progn -------------------------------------------------------------------------------------------
def _last(g: Gen, node: ir.Progn, f: PyFn) -> ir.Node:
    """Emit all but the last form of NODE for effect; the last (NIL when empty) gives the value."""
    for x in node.body[:-1]:
        g.eff(x, f)
    return node.body[-1] if node.body else ir.Const(NIL)


@rule("val", ir.Progn)
def val_progn(g: Gen, node: ir.Progn, f: PyFn) -> ast.expr:
    return g.val(_last(g, node, f), f)


@rule("test", ir.Progn)
def test_progn(g: Gen, node: ir.Progn, f: PyFn) -> ast.expr:
    return g.test(_last(g, node, f), f)


@rule("eff", ir.Progn)
def eff_progn(g: Gen, node: ir.Progn, f: PyFn) -> None:
    for x in node.body:
        g.eff(x, f)


@rule("ret", ir.Progn)
def ret_progn(g: Gen, node: ir.Progn, f: PyFn) -> None:
    g.ret(_last(g, node, f), f)


@rule("assign", ir.Progn)
def assign_progn(g: Gen, node: ir.Progn, f: PyFn, target: str) -> None:
    g.assign(_last(g, node, f), f, target)


# -- and, or -----------------------------------------------------------------------------------------
def _parts(nodes: list[ir.Node], f: PyFn, last_kind: Kind, kind: Kind) -> list[Result]:
    parts = [f.capture(lambda n=n: kind(n, f)) for n in nodes[:-1]]  # type: ignore[misc]
    parts.append(f.capture(lambda: last_kind(nodes[-1], f)))
    return parts


def _all(op: ast.boolop, exprs: list[ast.expr]) -> ast.expr:
    return exprs[0] if len(exprs) == 1 else located(ast.BoolOp, op=op, values=exprs)


def _nested_and(f: PyFn, parts: list[Result], target: str, fail: ast.expr) -> None:
    f.emit(assign(target, fail))
    opened = 0
    for r in parts[:-1]:
        f.block.extend(r.stmts)
        arm = if_(r.expr)
        f.emit(arm)
        f.push(arm.body)
        opened += 1
    last = parts[-1]
    f.block.extend(last.stmts)
    f.emit(assign(target, last.expr))
    for _ in range(opened):
        f.pop()


@rule("test", ir.And)
def test_and(g: Gen, node: ir.And, f: PyFn) -> ast.expr:
    parts = _parts(node.args, f, g.test, g.test)
    if not any(r.stmts for r in parts):
        return _all(ast.And(), [r.expr for r in parts])
    t = f.tmp()
    _nested_and(f, parts, t, num(False))
    return name(t)


@rule("val", ir.And)
def val_and(g: Gen, node: ir.And, f: PyFn) -> ast.expr:
    parts = _parts(node.args, f, g.val, g.test)
    if not any(r.stmts for r in parts):
        return if_exp(_all(ast.And(), [r.expr for r in parts[:-1]]), parts[-1].expr, name("NIL"))
    t = f.tmp()
    _nested_and(f, parts, t, name("NIL"))
    return name(t)


def _nested_or(f: PyFn, parts: list[Result], target: str, boolean: bool) -> None:
    opened = 0
    for k, r in enumerate(parts):
        f.block.extend(r.stmts)
        f.emit(assign(target, r.expr))
        if k < len(parts) - 1:
            arm = if_(not_(name(target)) if boolean else test_is(name(target), name("NIL")))
            f.emit(arm)
            f.push(arm.body)
            opened += 1
    for _ in range(opened):
        f.pop()


@rule("test", ir.Or)
def test_or(g: Gen, node: ir.Or, f: PyFn) -> ast.expr:
    parts = _parts(node.args, f, g.test, g.test)
    if not any(r.stmts for r in parts):
        return _all(ast.Or(), [r.expr for r in parts])
    t = f.tmp()
    _nested_or(f, parts, t, True)
    return name(t)


@rule("val", ir.Or)
def val_or(g: Gen, node: ir.Or, f: PyFn) -> ast.expr:
    parts = _parts(node.args, f, g.val, g.val)
    if not any(r.stmts for r in parts):
        e = parts[-1].expr
        for r in reversed(parts[:-1]):
            t = f.tmp()
            held = located(ast.NamedExpr, target=located(ast.Name, id=t, ctx=ast.Store()), value=r.expr)
            e = if_exp(test_is_not(held, name("NIL")), name(t), e)
        return e
    t = f.tmp()
    _nested_or(f, parts, t, False)
    return name(t)
