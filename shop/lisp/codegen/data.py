"""Constants, variables and assignments: the leaves of the tree."""

from __future__ import annotations

import ast

from .. import ir
from .core import Gen, PyFn, rule
from .pyast import call, item, located, name, num

__all__: list[str] = []


@rule("val", ir.Const)
def val_const(g: Gen, node: ir.Const, f: PyFn) -> ast.expr:
    return g.const(node.value)


@rule("test", ir.Const)
def test_const(g: Gen, node: ir.Const, f: PyFn) -> ast.expr:
    return num(not (node.value == () and type(node.value) is tuple))


@rule("val", ir.Ref)
def val_ref(g: Gen, node: ir.Ref, f: PyFn) -> ast.expr:
    return g.var_ref(node.var)


@rule("val", ir.GRef)
def val_gref(g: Gen, node: ir.GRef, f: PyFn) -> ast.expr:
    return name(g.names.global_var(node.name))


@rule("val", ir.Splice)
def val_splice(g: Gen, node: ir.Splice, f: PyFn) -> ast.expr:
    return call("_spl", name(g.names.constant(node.name)))


@rule("val", ir.SpliceData)
def val_splice_data(g: Gen, node: ir.SpliceData, f: PyFn) -> ast.expr:
    return call("_sd", name(g.names.constant(node.template)))


@rule("val", ir.Setq)
def val_setq(g: Gen, node: ir.Setq, f: PyFn) -> ast.expr:
    e = g.val(node.value, f)
    if node.var.boxed:
        g.set_var(node.var, e, f)
        return item(name(node.var.py), num(0))
    return located(ast.NamedExpr, target=located(ast.Name, id=node.var.py, ctx=ast.Store()), value=e)


@rule("eff", ir.Setq)
def eff_setq(g: Gen, node: ir.Setq, f: PyFn) -> None:
    g.set_var(node.var, g.val(node.value, f), f)


@rule("val", ir.GSetq)
def val_gsetq(g: Gen, node: ir.GSetq, f: PyFn) -> ast.expr:
    target = g.names.global_var(node.name)
    f.globals.add(target)
    return located(ast.NamedExpr, target=located(ast.Name, id=target, ctx=ast.Store()), value=g.val(node.value, f))


@rule("eff", ir.GSetq)
def eff_gsetq(g: Gen, node: ir.GSetq, f: PyFn) -> None:
    target = g.names.global_var(node.name)
    f.globals.add(target)
    f.emit(ast.Assign(targets=[located(ast.Name, id=target, ctx=ast.Store())], value=g.val(node.value, f)))
