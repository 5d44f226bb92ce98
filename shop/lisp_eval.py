"""A tiny, safe evaluator for the Lisp that SHOP2 domains embed.

``call``, ``eval``, ``assign``, ``:sort-by`` keys and operator costs are Lisp
forms.  We never run them as Python: this module interprets a whitelist of pure
functions (arithmetic with Lisp's number contagion, including single-float
rounding, comparisons and list functions).  Anything else is a
:class:`~shop.errors.ShopEvalError` naming the function; user functions can be
registered globally (:func:`register_function`) or per domain.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from fractions import Fraction
from typing import Any

from .errors import ShopEvalError
from .terms import Dotted, LispString, SingleFloat, format_term

__all__ = ["evaluate", "register_function", "GLOBAL_FUNCTIONS", "truthy", "T", "NIL", "lisp_equal"]

T = "T"
NIL: tuple[()] = ()

GLOBAL_FUNCTIONS: dict[str, Callable[..., Any]] = {}


def register_function(name: str, fn: Callable[..., Any]) -> None:
    """Allow ``(call NAME ...)``/``(eval (NAME ...))`` in every domain."""
    GLOBAL_FUNCTIONS[name.upper()] = fn


def truthy(x: Any) -> bool:
    return bool(x != ())


def _b(x: bool) -> Any:
    return T if x else NIL


def _is_num(x: Any) -> bool:
    return type(x) in (int, float, SingleFloat, Fraction)


def _norm(x: Any) -> Any:
    if type(x) is Fraction and x.denominator == 1:
        return int(x)
    return x


def _contagion(a: Any, b: Any, r: Any) -> Any:
    ta, tb = type(a), type(b)
    if ta is float or tb is float:
        return float(r)
    if ta is SingleFloat or tb is SingleFloat:
        return SingleFloat(float(r))
    return _norm(r)


def _check(args: tuple[Any, ...], name: str) -> bool:
    for a in args:
        if not _is_num(a):
            raise ShopEvalError(f"{name}: expected a number, found {format_term(a)}")
    return True


def _fl(x: Any) -> Any:
    # exact arithmetic for exact numbers; floats as Python floats
    return float(x) if type(x) in (float, SingleFloat) else x


def _arith(op: Callable[[Any, Any], Any], name: str) -> Callable[..., Any]:
    def binop(a: Any, b: Any) -> Any:
        return _contagion(a, b, op(_fl(a), _fl(b)))

    def f(*args: Any) -> Any:
        _check(args, name)
        if not args:
            return 0 if name == "+" else 1
        return functools.reduce(binop, args)

    return f


def _minus(*args: Any) -> Any:
    _check(args, "-")
    if len(args) == 1:
        return _contagion(args[0], args[0], -_fl(args[0]))
    return _arith(lambda a, b: a - b, "-")(*args)


def _divide(*args: Any) -> Any:
    _check(args, "/")
    if len(args) == 1:
        args = (1,) + args

    def binop(a: Any, b: Any) -> Any:
        if b == 0:
            raise ShopEvalError("/: division by zero")
        if type(a) in (int, Fraction) and type(b) in (int, Fraction):
            return _norm(Fraction(a) / Fraction(b))
        return _contagion(a, b, _fl(a) / _fl(b))

    return functools.reduce(binop, args)


def _compare(op: Callable[[Any, Any], bool], name: str) -> Callable[..., Any]:
    def f(*args: Any) -> Any:
        _check(args, name)
        return _b(all(op(args[i], args[i + 1]) for i in range(len(args) - 1)))

    return f


def _neq(*args: Any) -> Any:
    _check(args, "/=")
    return _b(len(set(args)) == len(args))


def _float(x: Any, proto: Any = None) -> Any:
    _check((x,), "float")
    if type(proto) is float:
        return float(x)
    if type(x) in (float, SingleFloat):
        return x
    return SingleFloat(float(x))


def _rem(a: Any, b: Any) -> Any:
    if type(a) in (float, SingleFloat) or type(b) in (float, SingleFloat):
        return math.fmod(_fl(a), _fl(b))
    return int(math.fmod(a, b))


def _round_like(fn: Callable[[Any], int], name: str) -> Callable[..., Any]:
    def f(x: Any, d: Any = 1) -> Any:
        _check((x, d), name)
        exact = type(x) not in (float, SingleFloat) and type(d) not in (float, SingleFloat)
        q = Fraction(x) / Fraction(d) if exact else _fl(x) / _fl(d)
        return fn(q)

    return f


def _round_half_even(q: Any) -> int:
    return int(round(q))


def lisp_equal(a: Any, b: Any) -> bool:
    return bool(type(a) is type(b) and a == b) or (
        _is_num(a) and _is_num(b) and type(a) is type(b) and a == b)


def _eql(a: Any, b: Any) -> Any:
    if _is_num(a) or _is_num(b):
        return _b(type(a) is type(b) and a == b)
    if type(a) is tuple and a != () or type(b) is tuple and b != ():
        return _b(a is b)
    return _b(a == b)


def _equal(a: Any, b: Any) -> Any:
    return _b(_equal_p(a, b))


def _equal_p(a: Any, b: Any) -> bool:
    if _is_num(a) or _is_num(b):
        return type(a) is type(b) and a == b
    if type(a) is tuple and type(b) is tuple:
        return len(a) == len(b) and all(_equal_p(x, y) for x, y in zip(a, b))
    return bool(a == b) and type(a) is type(b)


def _equalp(a: Any, b: Any) -> Any:
    def eqp(x: Any, y: Any) -> bool:
        if _is_num(x) and _is_num(y):
            return bool(x == y)
        if isinstance(x, str) and isinstance(y, str) and type(x) is type(y):
            return x.upper() == y.upper()
        if type(x) is tuple and type(y) is tuple:
            return len(x) == len(y) and all(eqp(p, q) for p, q in zip(x, y))
        return bool(x == y)

    return _b(eqp(a, b))


def _car(x: Any) -> Any:
    if x == ():
        return ()
    if type(x) is tuple:
        return x[0]
    if type(x) is Dotted:
        return x.items[0]
    raise ShopEvalError(f"car: expected a list, found {format_term(x)}")


def _cdr(x: Any) -> Any:
    if x == ():
        return ()
    if type(x) is tuple:
        return x[1:]
    if type(x) is Dotted:
        return x.items[1:] if len(x.items) > 1 else x.tail
    raise ShopEvalError(f"cdr: expected a list, found {format_term(x)}")


def _cons(a: Any, b: Any) -> Any:
    if type(b) is tuple:
        return (a,) + b
    if type(b) is Dotted:
        return Dotted((a,) + b.items, b.tail)
    return Dotted((a,), b)


def _list_arg(x: Any, name: str) -> tuple[Any, ...]:
    if type(x) is not tuple:
        raise ShopEvalError(f"{name}: expected a list, found {format_term(x)}")
    return x


def _append(*args: Any) -> Any:
    out: tuple[Any, ...] = ()
    for a in args[:-1]:
        out += _list_arg(a, "append")
    if not args:
        return ()
    last = args[-1]
    if type(last) is tuple:
        return out + last
    return Dotted(out, last) if out else last


def _nth(n: Any, lst: Any) -> Any:
    lst = _list_arg(lst, "nth")
    return lst[n] if 0 <= n < len(lst) else ()


def _member(x: Any, lst: Any) -> Any:
    lst = _list_arg(lst, "member")
    for i, e in enumerate(lst):
        if _eql(x, e) == T:
            return lst[i:]
    return ()


def _assoc(x: Any, lst: Any) -> Any:
    for e in _list_arg(lst, "assoc"):
        if _car(e) == x:
            return e
    return ()


def _length(x: Any) -> Any:
    if isinstance(x, LispString):
        return len(x)
    return len(_list_arg(x, "length"))


def _nthfn(i: int) -> Callable[[Any], Any]:
    def f(x: Any) -> Any:
        x = _list_arg(x, "nth")
        return x[i] if len(x) > i else ()

    return f


BUILTINS: dict[str, Callable[..., Any]] = {
    "+": _arith(lambda a, b: a + b, "+"),
    "*": _arith(lambda a, b: a * b, "*"),
    "-": _minus,
    "/": _divide,
    "1+": lambda x: _arith(lambda a, b: a + b, "1+")(x, 1),
    "1-": lambda x: _arith(lambda a, b: a - b, "1-")(x, 1),
    "<": _compare(lambda a, b: a < b, "<"),
    ">": _compare(lambda a, b: a > b, ">"),
    "<=": _compare(lambda a, b: a <= b, "<="),
    ">=": _compare(lambda a, b: a >= b, ">="),
    "=": _compare(lambda a, b: a == b, "="),
    "/=": _neq,
    "MAX": lambda *a: (_check(a, "max"), functools.reduce(lambda x, y: y if y > x else x, a))[1],
    "MIN": lambda *a: (_check(a, "min"), functools.reduce(lambda x, y: y if y < x else x, a))[1],
    "ABS": lambda x: (_check((x,), "abs"), abs(x) if type(x) is not SingleFloat else SingleFloat(abs(x)))[1],
    "FLOAT": _float,
    "SQRT": lambda x: (_check((x,), "sqrt"), SingleFloat(math.sqrt(x)) if type(x) is not float else math.sqrt(x))[1],
    "EXPT": lambda a, b: (_check((a, b), "expt"), _contagion(a, b, _fl(a) ** _fl(b)))[1],
    "MOD": lambda a, b: (_check((a, b), "mod"), _contagion(a, b, _fl(a) % _fl(b)))[1],
    "REM": lambda a, b: (_check((a, b), "rem"), _contagion(a, b, _rem(a, b)))[1],
    "FLOOR": _round_like(math.floor, "floor"),
    "CEILING": _round_like(math.ceil, "ceiling"),
    "TRUNCATE": _round_like(math.trunc, "truncate"),
    "ROUND": _round_like(_round_half_even, "round"),
    "ZEROP": lambda x: _b(x == 0),
    "PLUSP": lambda x: _b(x > 0),
    "MINUSP": lambda x: _b(x < 0),
    "EVENP": lambda x: _b(x % 2 == 0),
    "ODDP": lambda x: _b(x % 2 == 1),
    "NUMBERP": lambda x: _b(_is_num(x)),
    "INTEGERP": lambda x: _b(type(x) is int),
    "SYMBOLP": lambda x: _b(x == () or type(x) is str),
    "LISTP": lambda x: _b(type(x) in (tuple, Dotted)),
    "CONSP": lambda x: _b(type(x) is Dotted or (type(x) is tuple and x != ())),
    "ATOM": lambda x: _b(not (type(x) is Dotted or (type(x) is tuple and x != ()))),
    "NULL": lambda x: _b(x == ()),
    "NOT": lambda x: _b(x == ()),
    "EQ": _eql,
    "EQL": _eql,
    "EQUAL": _equal,
    "EQUALP": _equalp,
    "LIST": lambda *a: tuple(a),
    "LIST*": lambda *a: functools.reduce(lambda acc, x: _cons(x, acc), reversed(a[:-1]), a[-1]),
    "CONS": _cons,
    "CAR": _car,
    "FIRST": _car,
    "CDR": _cdr,
    "REST": _cdr,
    "SECOND": _nthfn(1),
    "THIRD": _nthfn(2),
    "FOURTH": _nthfn(3),
    "NTH": _nth,
    "LAST": lambda x: _list_arg(x, "last")[-1:],
    "LENGTH": _length,
    "APPEND": _append,
    "REVERSE": lambda x: tuple(reversed(_list_arg(x, "reverse"))),
    "MEMBER": _member,
    "ASSOC": _assoc,
    "IDENTITY": lambda x: x,
}


class _Fn:
    """A function object, the value of #'name."""

    __slots__ = ("name", "fn")

    def __init__(self, name: str, fn: Callable[..., Any]) -> None:
        self.name = name
        self.fn = fn

    def __call__(self, *args: Any) -> Any:
        return self.fn(*args)


def _lookup(name: Any, functions: Mapping[str, Callable[..., Any]] | None) -> Callable[..., Any]:
    if isinstance(name, _Fn):
        return name.fn
    if type(name) is not str:
        raise ShopEvalError(f"not a function: {format_term(name)}")
    if functions and name in functions:
        return functions[name]
    if name in GLOBAL_FUNCTIONS:
        return GLOBAL_FUNCTIONS[name]
    if name in BUILTINS:
        return BUILTINS[name]
    raise ShopEvalError(
        f"function {name} is not in the whitelist of pure functions that call/eval may run "
        f"(register it with shop.register_function or Domain.register_function)")


def evaluate(form: Any, functions: Mapping[str, Callable[..., Any]] | None = None) -> Any:
    """Evaluate FORM, a substituted Lisp expression, with the whitelist."""
    t = type(form)
    if t is str:
        if form == T or form[:1] == ":":
            return form
        raise ShopEvalError(f"unbound variable {form} (a symbol evaluated as a Lisp variable)")
    if t is not tuple:
        if t is Dotted:
            raise ShopEvalError(f"cannot evaluate dotted list {format_term(form)}")
        return form  # numbers, strings
    if not form:
        return NIL
    head = form[0]
    if head == "QUOTE":
        return form[1]
    if head == "FUNCTION":
        name = form[1]
        return _Fn(str(name), _lookup(name, functions))
    if head == "CALL" or head == "FUNCALL":
        fn = form[1]
        if type(fn) is tuple:
            fnv = evaluate(fn, functions)
            f = _lookup(fnv, functions)
        else:
            f = _lookup(fn, functions)
        return f(*[evaluate(a, functions) for a in form[2:]])
    if head == "EVAL":
        return evaluate(evaluate(form[1], functions), functions)
    if head == "IF":
        if truthy(evaluate(form[1], functions)):
            return evaluate(form[2], functions)
        return evaluate(form[3], functions) if len(form) > 3 else NIL
    if head == "AND":
        v: Any = T
        for a in form[1:]:
            v = evaluate(a, functions)
            if not truthy(v):
                return NIL
        return v
    if head == "OR":
        for a in form[1:]:
            v = evaluate(a, functions)
            if truthy(v):
                return v
        return NIL
    if head == "PROGN":
        v = NIL
        for a in form[1:]:
            v = evaluate(a, functions)
        return v
    if head == "APPLY":
        f = _lookup(evaluate(form[1], functions), functions)
        args = [evaluate(a, functions) for a in form[2:]]
        return f(*(args[:-1] + list(_list_arg(args[-1], "apply"))))
    if type(head) is not str:
        raise ShopEvalError(f"illegal function call {format_term(form)}")
    f = _lookup(head, functions)
    return f(*[evaluate(a, functions) for a in form[1:]])


def make_predicate(fn_value: Any, functions: Mapping[str, Callable[..., Any]] | None) -> Callable[[Any, Any], bool]:
    f = _lookup(fn_value, functions)
    return lambda a, b: truthy(f(a, b))
