"""``block``/``return-from`` and the other non-local exits: ``unwind-protect``, ``catch``/``throw``,
``handler-case``.

A ``return-from`` leaves its block the cheapest way the analyzer found: a
``return`` (the function's own block), a ``break`` (a loop around the
block), or an exception carrying a tag made when the block is entered.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

from .. import ir
from .core import Gen, PyFn, rule
from .pyast import assign, attr, call, if_, located, name, num, test_is_not, tuple_

__all__ = ["catch_exits_open", "catch_exits_close"]


def catch_exits_open(g: Gen, info: ir.BlockInfo | None, f: PyFn) -> ast.Try | None:
    """Open the ``try`` that catches the ``return-from`` forms raised to INFO (if any are)."""
    if info is None or not info.raises:
        return None
    assert info.tag is not None
    f.emit(assign(info.tag.py, call("_Tag")))
    guard = ast.Try(body=[], handlers=[], orelse=[], finalbody=[])
    f.emit(guard)
    f.push(guard.body)
    return guard


def catch_exits_close(g: Gen, info: ir.BlockInfo | None, f: PyFn, guard: ast.Try | None, result: str) -> None:
    """Close it: a raised exit's value becomes RESULT."""
    if guard is None or info is None:
        return
    assert info.tag is not None
    f.pop()
    tag = info.tag.py
    _catch_tagged(g, f, guard, "_BX", lambda e: test_is_not(attr(name(e), "tag"), name(tag)), result)


def _try(f: PyFn, body: Callable[[], None]) -> ast.Try:
    """Emit a ``try`` holding what BODY emits; the caller adds its handlers or its ``finally``."""
    guard = ast.Try(body=[], handlers=[], orelse=[], finalbody=[])
    f.emit(guard)
    with f.into(guard.body):
        body()
    return guard


def _handler(g: Gen, f: PyFn, guard: ast.Try, exc_type: str) -> tuple[ast.ExceptHandler, str]:
    """Add ``except EXC_TYPE as e`` to GUARD: the handler, for the caller to fill, and the name ``e``."""
    e = f.tmp()
    handler = g.locate(ast.ExceptHandler(type=name(exc_type), name=e, body=[]), f.pos)
    guard.handlers.append(handler)
    return handler, e


def _catch_tagged(g: Gen, f: PyFn, guard: ast.Try, exc_type: str, mismatch: Callable[[str], ast.expr],
                  target: str) -> None:
    """Catch an exit (``return-from`` raised, ``throw``) that carries a tag and a value, for this form only.

    ``except EXC_TYPE as e: if MISMATCH(e): raise`` passes another form's
    exit on; the one meant here sets TARGET to the value it carries.
    """
    handler, e = _handler(g, f, guard, exc_type)
    with f.into(handler.body):
        f.emit(if_(mismatch(e), [g.locate(ast.Raise(), f.pos)]))
        f.emit(assign(target, attr(name(e), "value")))


def _block(g: Gen, info: ir.BlockInfo, f: PyFn, body: Callable[[], None]) -> None:
    """Run BODY inside the constructs that INFO's exits need (try for raises, a loop for breaks)."""
    guard = catch_exits_open(g, info, f)
    if info.breaks:
        loop = ast.While(test=num(True), body=[], orelse=[])
        f.emit(loop)
        with f.into(loop.body):
            body()
            f.emit(ast.Break())
    else:
        body()
    catch_exits_close(g, info, f, guard, info.py)


@rule("assign", ir.Block)
def assign_block(g: Gen, node: ir.Block, f: PyFn, target: str) -> None:
    info = node.info
    if not info.breaks and not info.raises:
        g.assign(node.body, f, target)
        return
    _block(g, info, f, lambda: g.assign(node.body, f, info.py))
    f.emit(assign(target, name(info.py)))


@rule("ret", ir.Block)
def ret_block(g: Gen, node: ir.Block, f: PyFn) -> None:
    info = node.info
    if not info.breaks and not info.raises:
        g.ret(node.body, f)
        return
    _block(g, info, f, lambda: g.assign(node.body, f, info.py))
    f.emit(ast.Return(value=tuple_([name(info.py)]) if f.mv else name(info.py)))


@rule("val", ir.ReturnFrom)
def val_return_from(g: Gen, node: ir.ReturnFrom, f: PyFn) -> ast.expr:
    info = node.info
    if node.mode == "return":
        g.ret(node.value, f)
    elif node.mode == "break":
        g.assign(node.value, f, info.py)
        f.emit(ast.Break())
    else:
        assert info.tag is not None
        f.emit(ast.Raise(exc=call("_BX", name(info.tag.py), g.val(node.value, f)), cause=None))
    return name("NIL")


@rule("eff", ir.ReturnFrom)
def eff_return_from(g: Gen, node: ir.ReturnFrom, f: PyFn) -> None:
    val_return_from(g, node, f)


@rule("assign", ir.UnwindProtect)
def assign_unwind_protect(g: Gen, node: ir.UnwindProtect, f: PyFn, target: str) -> None:
    guard = _try(f, lambda: g.assign(node.form, f, target))
    with f.into(guard.finalbody):
        g.eff(node.cleanup, f)


@rule("assign", ir.Catch)
def assign_catch(g: Gen, node: ir.Catch, f: PyFn, target: str) -> None:
    tag = g.stable(g.val(node.tag, f), f)
    guard = _try(f, lambda: g.assign(node.body, f, target))

    def another_tag(e: str) -> ast.expr:  # catch and throw match their tags with eq
        return located(ast.UnaryOp, op=ast.Not(), operand=call("_eq", attr(name(e), "tag"), tag))

    _catch_tagged(g, f, guard, "_TH", another_tag, target)


@rule("val", ir.Throw)
def val_throw(g: Gen, node: ir.Throw, f: PyFn) -> ast.expr:
    tag, value = g.args([node.tag, node.value], f)
    f.emit(ast.Raise(exc=call("_TH", tag, value), cause=None))
    return name("NIL")


@rule("assign", ir.HandlerCase)
def assign_handler_case(g: Gen, node: ir.HandlerCase, f: PyFn, target: str) -> None:
    guard = _try(f, lambda: g.assign(node.form, f, target))
    handler, e = _handler(g, f, guard, "_ERRORS")
    with f.into(handler.body):
        cond = f.tmp()
        f.emit(assign(cond, call("_condition", name(e))))
        arms = handler.body
        for spec, var, body in node.clauses:
            arm = g.locate(if_(call("_handles", name(g.names.constant(spec)), name(cond))), f.pos)
            arms.append(arm)
            with f.into(arm.body):
                if var is not None:
                    g.bind_var(var, name(cond), f)
                g.assign(body, f, target)
            arms = arm.orelse
        arms.append(g.locate(ast.Raise(), f.pos))
