"""``lambda``, ``defun`` and ``labels``: Lisp functions as Python functions.

A function without free variables is defined once at module level; one
with free variables is made by a factory taking them.  A ``defun`` makes
two: the plain function and its multiple-value twin (``m``), which returns
a tuple of all its values.  Every function counts a step of fuel on entry.
"""

from __future__ import annotations

import ast

from .. import ir
from .core import Gen, PyFn, rule
from .pyast import HERE, assign, attr, call, if_, if_exp, item, located, name, num, store, test_is, test_is_not, tuple_

__all__ = ["closure", "function_def"]


@rule("val", ir.Lambda)
def val_lambda(g: Gen, node: ir.Lambda, f: PyFn) -> ast.expr:
    return closure(g, node, mv=False)


def closure(g: Gen, node: ir.Lambda, mv: bool, skip: frozenset[ir.Var] = frozenset()) -> ast.expr:
    """The expression making NODE's function (its definition goes to module level)."""
    fname = g.names.fresh("L")
    free = [v for v in node.fn.free if v not in skip]
    body = function_body(g, node, mv)
    g.functions[fname] = node.name
    g.names.described[fname] = f"function {node.name}"
    label = _label(g, fname, node.name)
    fdef = function_def(g, fname, params(node), body)
    if not free:
        g.module.extend([fdef, label])
        return name(fname)
    factory = g.names.fresh("M")
    made = [fdef, label, g.locate(ast.Return(value=name(fname)), None)]
    g.module.append(function_def(g, factory, _plain_params([v.py for v in free]), None, made))
    return call(factory, *[name(v.py) for v in free])


def _label(g: Gen, fname: str, lisp_name: str) -> ast.stmt:
    """``F.lisp_name = k``: the function's Lisp name, for printing it."""
    target = attr(name(fname), "lisp_name", ast.Store())
    return g.locate(assign(target, name(g.names.constant(lisp_name))), None)  # type: ignore[no-any-return]


def _plain_params(names: list[str]) -> ast.arguments:
    return ast.arguments(posonlyargs=[], args=[located(ast.arg, arg=n) for n in names], vararg=None, kwonlyargs=[],
                         kw_defaults=[], kwarg=None, defaults=[])


def params(node: ir.Lambda) -> ast.arguments:
    """Required, then optional (defaulting to the unsupplied marker), then one *rest for &rest and &key."""
    args = [located(ast.arg, arg=v.py) for v in node.req] + [located(ast.arg, arg=v.py) for v, _, _ in node.opt]
    vararg = None
    if node.rest is not None or node.key_rest:
        vararg = located(ast.arg, arg=node.rest.py if node.rest is not None else "_krest")
    return ast.arguments(posonlyargs=[], args=args, vararg=vararg, kwonlyargs=[], kw_defaults=[], kwarg=None,
                         defaults=[name("_U") for _ in node.opt])


def function_def(g: Gen, fname: str, args: ast.arguments, body: PyFn | None,
                 stmts: list[ast.stmt] | None = None) -> ast.FunctionDef:
    """``def FNAME(ARGS):`` with BODY's statements (or STMTS), its globals declared first."""
    if body is not None:
        stmts = list(body.body)
        if body.globals:
            stmts.insert(0, g.locate(ast.Global(names=sorted(body.globals)), None))
    assert stmts is not None
    pos = g.where.get(stmts[0].lineno) if stmts else None
    if not stmts:
        stmts = [g.locate(ast.Return(value=name("NIL")), None)]
    fdef = ast.FunctionDef(name=fname, args=args, body=stmts, decorator_list=[], returns=None, type_comment=None)
    return g.locate(fdef, pos)  # type: ignore[no-any-return]


def _supplied(var: ir.Var) -> ast.expr:
    return if_exp(test_is_not(name(var.py), name("_U")), name("T"), name("NIL"))


def _default(g: Gen, f: PyFn, var: ir.Var, default: ir.Node | None) -> None:
    """``if VAR is _U: VAR = DEFAULT`` (NIL without one)."""
    arm = if_(test_is(name(var.py), name("_U")))
    f.emit(arm)
    with f.into(arm.body):
        f.emit(assign(var.py, g.val(default, f) if default is not None else name("NIL")))


def function_body(g: Gen, node: ir.Lambda, mv: bool) -> PyFn:
    f = PyFn(g, mv, node.fn)
    f.pos = node.pos
    saved = HERE.loc
    HERE.loc = g.line_of(node.pos)
    try:
        _function_body(g, node, f)
    finally:
        HERE.loc = saved
    return f


def _function_body(g: Gen, node: ir.Lambda, f: PyFn) -> None:
    f.tick()

    def box(var: ir.Var) -> None:
        if var.boxed:
            f.emit(assign(var.py, located(ast.List, elts=[name(var.py)], ctx=ast.Load())))
        g.shadow(var, f)

    for var in node.req:
        box(var)
    for var, default, supplied in node.opt:
        if supplied is not None:
            g.bind_var(supplied, _supplied(var), f)
        _default(g, f, var, default)
        box(var)
    restname = node.rest.py if node.rest is not None else "_krest"
    kv = ""
    if node.keys or node.key_rest:
        keys = name(g.names.constant(tuple(k for k, _, _, _ in node.keys)))
        kv = f.tmp()
        f.emit(assign(kv, call("_keys", name(restname), keys, num(node.allow_other))))
    if node.rest is not None:
        f.emit(assign(node.rest.py, call("_tolist", name(node.rest.py))))
        box(node.rest)
    for i, (_, var, default, supplied) in enumerate(node.keys):
        f.emit(assign(var.py, item(name(kv), num(i))))
        if supplied is not None:
            g.bind_var(supplied, _supplied(var), f)
        _default(g, f, var, default)
        box(var)
    for var, init in node.aux:
        g.bind_var(var, g.val(init, f), f)
    if node.specials:
        let = ir.Let([(special, ir.Ref(var)) for var, special in node.specials], node.body, False)
        g.ret(let, f)
    else:
        g.ret(node.body, f)


@rule("val", ir.Defun)
def val_defun(g: Gen, node: ir.Defun, f: PyFn) -> ast.expr:
    fname = g.names.function(node.name)
    i = g.names.index(node.name)
    plain = closure(g, node.fn, mv=False)
    twin = closure(g, node.fn, mv=True)
    f.globals.update((fname, f"m{i}"))
    f.emit(assign(fname, plain))
    f.emit(assign(f"m{i}", twin))
    return name(g.names.constant(node.name))


def _labels(g: Gen, node: ir.Labels, f: PyFn) -> None:
    """A factory defining the mutually recursive functions over the variables they close over."""
    members = frozenset(v for v, _ in node.fns)
    outer: list[ir.Var] = []
    for _, lam in node.fns:
        for v in lam.fn.free:
            if v not in members and v not in outer:
                outer.append(v)
    factory = g.names.fresh("G")
    made: list[ast.stmt] = []
    for var, lam in node.fns:
        body = function_body(g, lam, mv=False)
        g.functions[var.py] = lam.name
        g.names.described[var.py] = f"function {lam.name}"
        made.append(function_def(g, var.py, params(lam), body))
        made.append(_label(g, var.py, lam.name))
    made.append(g.locate(ast.Return(value=tuple_([name(v.py) for v, _ in node.fns])), None))
    g.module.append(function_def(g, factory, _plain_params([v.py for v in outer]), None, made))
    targets = tuple_([store(v.py) for v, _ in node.fns], ast.Store())
    f.emit(assign(targets, call(factory, *[name(v.py) for v in outer])))


@rule("assign", ir.Labels)
def assign_labels(g: Gen, node: ir.Labels, f: PyFn, target: str) -> None:
    _labels(g, node, f)
    g.assign(node.body, f, target)


@rule("ret", ir.Labels)
def ret_labels(g: Gen, node: ir.Labels, f: PyFn) -> None:
    _labels(g, node, f)
    g.ret(node.body, f)


@rule("eff", ir.Labels)
def eff_labels(g: Gen, node: ir.Labels, f: PyFn) -> None:
    _labels(g, node, f)
    g.eff(node.body, f)


