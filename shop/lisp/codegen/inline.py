"""Inline expansions of the hottest builtins: arithmetic, comparisons, type tests, accessors, aref.

Each expansion returns None when it does not apply (another number of
arguments), and the call goes to the builtin.  Fixnum arithmetic is done
by Python's operators and checked afterwards: only int op int gives an int,
and only a fixnum-sized one stays on the fast path; anything else goes to
the builtin with Lisp's contagion, errors and memory charges.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

from .. import ir
from .core import Gen, PyFn
from .pyast import attr, call, if_exp, item, located, name, not_, num, starts_lower, test_is, test_is_not

__all__ = ["INLINE", "INLINE_TEST", "compare_expr"]

Inline = Callable[[Gen, ir.Call, PyFn], ast.expr | None]

_COMPARE: dict[str, tuple[type[ast.cmpop], str]] = {
    "<": (ast.Lt, "lt2"), ">": (ast.Gt, "gt2"), "<=": (ast.LtE, "le2"), ">=": (ast.GtE, "ge2"),
    "=": (ast.Eq, "num_eq2"),
}
_ARITH: dict[str, tuple[type[ast.operator], str]] = {"+": (ast.Add, "add2"), "-": (ast.Sub, "sub2")}


def _type_of(e: ast.expr) -> ast.expr:
    return call("_type", e)


def _is_int(e: ast.expr) -> ast.expr:
    return test_is(_type_of(e), name("_int"))


def compare_expr(test: str, a: ast.expr, b: ast.expr) -> ast.expr:
    """``a op b`` when both are fixnums, else the builtin's comparison (A and B are read twice)."""
    op, fn = _COMPARE[test]
    both_int = located(ast.Compare, left=_type_of(a), ops=[ast.Is(), ast.Is()], comparators=[name("_int"), _type_of(b)])
    return if_exp(both_int, located(ast.Compare, left=a, ops=[op()], comparators=[b]), call("_" + fn, a, b))


def _two(g: Gen, node: ir.Call, f: PyFn) -> tuple[ast.expr, ast.expr] | None:
    if len(node.args) != 2:
        return None
    a, b = g.args(node.args, f)
    return g.stable(a, f), g.stable(b, f)


_FIXNUM = 1 << 62
"""The fast path's bound (SBCL's fixnums): a bigger sum goes to the builtin, which charges a big one."""


def _checked(g: Gen, f: PyFn, op: type[ast.operator], fn: str, a: ast.expr, b: ast.expr) -> ast.expr:
    """``t if _type(t := a op b) is _int and -2**62 <= t < 2**62 else _fn(a, b)``.

    Only int op int gives an int; the bound sends a big result to the builtin
    (computed again there), so a loop growing one integer is charged to the
    memory cap and refused over the size limit as ``funcall`` of ``+`` is.
    """
    t = f.tmp()
    total = located(ast.BinOp, left=a, op=op(), right=b)
    held = located(ast.NamedExpr, target=located(ast.Name, id=t, ctx=ast.Store()), value=total)
    small = located(ast.Compare, left=num(-_FIXNUM), ops=[ast.LtE(), ast.Lt()], comparators=[name(t), num(_FIXNUM)])
    fast = located(ast.BoolOp, op=ast.And(), values=[test_is(_type_of(held), name("_int")), small])
    return if_exp(fast, name(t), call("_" + fn, a, b))


def _inline_arith(op: str) -> Inline:
    pyop, fn = _ARITH[op]

    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        if len(node.args) == 1 and op == "-":
            (a,) = g.args(node.args, f)
            a = g.stable(a, f)
            negated = located(ast.UnaryOp, op=ast.USub(), operand=a)
            not_float = located(ast.Compare, left=_type_of(a), ops=[ast.NotIn()], comparators=[name("_FLOATS")])
            same_float = call(_type_of(a), located(ast.UnaryOp, op=ast.USub(), operand=a))
            other = if_exp(not_float, call("_sub2", num(0), a), same_float)
            return if_exp(_is_int(a), negated, other)
        if len(node.args) < 2:
            return None
        # int op int is the only way to an int result: check the result, not both operands
        # (a Python TypeError from other operands is reported as a Lisp type error)
        exprs = g.args(node.args, f)
        acc = g.stable(exprs[0], f)
        for k, e in enumerate(exprs[1:], start=2):
            b = g.stable(e, f)
            step = _checked(g, f, pyop, fn, acc, b)
            acc = g.stable(step, f) if k < len(exprs) else step
        return acc

    return inline


def _inline_incr(pyop: type[ast.operator], fn: str) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        if len(node.args) != 1:
            return None
        (a,) = g.args(node.args, f)
        a = g.stable(a, f)
        return _checked(g, f, pyop, fn, a, num(1))

    return inline


def _inline_compare(op: str) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        ab = _two(g, node, f)
        if ab is None:
            return None
        return compare_expr(op, *ab)

    return inline


def _value_of_test(test: Inline) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        e = test(g, node, f)
        return None if e is None else if_exp(e, name("T"), name("NIL"))

    return inline


_TYPE_TESTS: dict[str, tuple[Callable[[ast.expr], ast.expr], bool]] = {
    # each test of its argument, and whether it reads the argument twice
    "CONSP": (lambda a: test_is(_type_of(a), name("Cons")), False),
    "ATOM": (lambda a: test_is_not(_type_of(a), name("Cons")), False),
    "LISTP": (lambda a: located(ast.BoolOp, op=ast.Or(),
                                values=[test_is(_type_of(a), name("Cons")), test_is(a, name("NIL"))]), True),
    "INTEGERP": (lambda a: test_is(_type_of(a), name("_int")), False),
    "STRINGP": (lambda a: test_is(_type_of(a), name("_LS")), False),
    "HASH-TABLE-P": (lambda a: test_is(_type_of(a), name("_HT")), False),
}


def _inline_type_test(type_name: str) -> Inline:
    build, twice = _TYPE_TESTS[type_name]

    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        if len(node.args) != 1:
            return None
        (a,) = g.args(node.args, f)
        a = g.named(a, f)
        if twice:
            a = g.stable(a, f)
        return build(a)

    return inline


def _inline_not(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    if len(node.args) != 1:
        return None
    return not_(g.test(node.args[0], f))


def _inline_not_value(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    if len(node.args) != 1:
        return None
    return if_exp(test_is(g.named(g.val(node.args[0], f), f), name("NIL")), name("T"), name("NIL"))


def _inline_eq(fn: str) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        if len(node.args) != 2:
            return None
        return call("_" + fn, *g.args(node.args, f))

    return inline


def _inline_accessor(field_name: str, fallback: str) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        if len(node.args) != 1:
            return None
        (a,) = g.args(node.args, f)
        if not starts_lower(a):
            return call(fallback, a)
        a = g.stable(a, f)
        return if_exp(test_is(_type_of(a), name("Cons")), attr(a, field_name), call(fallback, a))

    return inline


def _inline_direct(by_arity: dict[int, str]) -> Inline:
    def inline(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
        fn = by_arity.get(len(node.args))
        if fn is None:
            return None
        return call(fn, *g.args(node.args, f))

    return inline


def _nonnegative(e: ast.expr) -> ast.expr:
    return located(ast.Compare, left=e, ops=[ast.GtE()], comparators=[num(0)])


def _inline_aref(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    if not 2 <= len(node.args) <= 3:
        return None
    var = g.shadowed(node.args[0], f)
    if var is None:
        return call("_aref1" if len(node.args) == 2 else "_aref2", *g.args(node.args, f))
    v = var.py
    idx = [g.stable(e, f) for e in g.args(node.args[1:], f)]
    if len(idx) == 1:
        (i,) = idx
        return if_exp(_nonnegative(i), item(name(v + "a"), i), call("_aref1", name(v), i))
    i, j = idx
    row = g.row_of(node, var)
    slow = call("_aref2", name(v), i, j)
    if row is not None:
        return if_exp(_nonnegative(j), item(name(row), j), slow)
    both = _nonnegative(located(ast.BinOp, left=i, op=ast.BitOr(), right=j))
    return if_exp(both, item(item(name(v + "b"), i), j), slow)


def _inline_cons(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    if len(node.args) != 2:
        return None
    return call("_kons", *g.args(node.args, f))


def _inline_zerop(g: Gen, node: ir.Call, f: PyFn) -> ast.expr | None:
    if len(node.args) != 1:
        return None
    (a,) = g.args(node.args, f)
    a = g.stable(a, f)
    return if_exp(_is_int(a), located(ast.Compare, left=a, ops=[ast.Eq()], comparators=[num(0)]),
                  call("_truthy", call("_zerop", a)))


INLINE_TEST: dict[str, Inline] = {
    **{op: _inline_compare(op) for op in _COMPARE},
    **{type_name: _inline_type_test(type_name) for type_name in _TYPE_TESTS},
    "NOT": _inline_not,
    "NULL": _inline_not,
    "EQ": _inline_eq("eq"),
    "EQL": _inline_eq("eql"),
    "EQUAL": _inline_eq("equal"),
    "ZEROP": _inline_zerop,
}

INLINE: dict[str, Inline] = {
    "+": _inline_arith("+"),
    "-": _inline_arith("-"),
    "*": _inline_direct({2: "_mul2"}),
    "1+": _inline_incr(ast.Add, "add2"),
    "1-": _inline_incr(ast.Sub, "sub2"),
    "CAR": _inline_accessor("car", "_car"),
    "FIRST": _inline_accessor("car", "_car"),
    "CDR": _inline_accessor("cdr", "_cdr"),
    "REST": _inline_accessor("cdr", "_cdr"),
    "CONS": _inline_cons,
    "AREF": _inline_aref,
    "SVREF": _inline_aref,
    "(SETF AREF)": _inline_direct({3: "_aset1", 4: "_aset2"}),
    "(SETF SVREF)": _inline_direct({3: "_aset1"}),
    "GETHASH": _inline_direct({2: "_gethash", 3: "_gethash"}),
    **{n: _value_of_test(t) for n, t in INLINE_TEST.items() if n not in ("NOT", "NULL")},
    "NOT": _inline_not_value,
    "NULL": _inline_not_value,
}
