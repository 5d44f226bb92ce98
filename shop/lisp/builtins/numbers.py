"""Arithmetic with Common Lisp's number contagion, as SBCL computes it.

Rationals are exact (``int``, normalised ``Fraction``).  When a float meets a
rational, the rational is first converted to the float's format, then the
operation is done in that format (a single-float result is rounded to 32
bits after every operation, so sums print as SBCL's do).  Comparisons are
exact, as the standard requires (Python compares int, Fraction and float
exactly), and are those of :mod:`shop.lisp_eval`.  Integers are unbounded,
so ``*``, ``expt`` and ``ash`` refuse a result over ``MAX_INTEGER_BITS``
before computing it.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ...lisp_eval import BUILTINS as _WHITELIST
from ...lisp_eval import _float as _lisp_float
from ...terms import SingleFloat
from ..errors import LispMemoryLimit, LispRuntimeError
from ..printer import prin1_to_string
from ..values import NIL, T
from .registry import builtin

__all__ = ["add2", "sub2", "mul2", "div2", "lt2", "gt2", "le2", "ge2", "num_eq2", "MAX_INTEGER_BITS",
           "check_number", "check_integer", "number_name"]

MAX_INTEGER_BITS = 1 << 23
"""Integers above 2**MAX_INTEGER_BITS (a mebibyte each) are refused."""

_FLOATS = (SingleFloat, float)


def number_name(x: Any) -> str:
    return prin1_to_string(x)


def _type_error(who: str, what: str, x: Any) -> LispRuntimeError:
    return LispRuntimeError(f"{who}: expected {what}, found {number_name(x)}", condition_type="TYPE-ERROR")


def check_number(x: Any, who: str) -> Any:
    t = type(x)
    if t is int or t is SingleFloat or t is float or t is Fraction:
        return x
    raise _type_error(who, "a number", x)


def check_integer(x: Any, who: str) -> int:
    if type(x) is int:
        return x
    raise _type_error(who, "an integer", x)


def _norm(r: Any) -> Any:
    if type(r) is Fraction and r.denominator == 1:
        return int(r)
    return r


def _finite(r: float, who: str) -> float:
    if math.isinf(r) or math.isnan(r):
        raise LispRuntimeError(f"{who}: floating-point overflow or invalid operation")
    return r


def _generic(a: Any, b: Any, op: Callable[[Any, Any], Any], who: str) -> Any:
    """A binary operation with contagion; the rational case exact."""
    ta, tb = type(a), type(b)
    check_number(a, who)
    check_number(b, who)
    if ta is float or tb is float:
        return _finite(float(op(float(a), float(b))), who)
    if ta is SingleFloat or tb is SingleFloat:
        x = a if ta is SingleFloat else SingleFloat(float(a))
        y = b if tb is SingleFloat else SingleFloat(float(b))
        return SingleFloat(_finite(op(float(x), float(y)), who))
    return _norm(op(a, b))


def add2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        return a + b
    return _generic(a, b, operator.add, "+")


def sub2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        return a - b
    return _generic(a, b, operator.sub, "-")


def _big_product(a: int, b: int) -> None:
    if a.bit_length() + b.bit_length() > MAX_INTEGER_BITS:
        raise LispMemoryLimit(f"*: the product would have more than {MAX_INTEGER_BITS} bits")


def mul2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        if -0x100000000 < a < 0x100000000 and -0x100000000 < b < 0x100000000:
            return a * b
        _big_product(a, b)
        return a * b
    return _generic(a, b, operator.mul, "*")


def _divide(a: Any, b: Any) -> Any:
    if type(a) in _FLOATS or type(b) in _FLOATS:
        if b == 0:
            raise LispRuntimeError("/: division by zero", condition_type="DIVISION-BY-ZERO")
        return a / b
    if b == 0:
        raise LispRuntimeError("/: division by zero", condition_type="DIVISION-BY-ZERO")
    return Fraction(a) / Fraction(b)


def div2(a: Any, b: Any) -> Any:
    return _generic(a, b, _divide, "/")


@builtin("+")
def plus(*args: Any) -> Any:
    if not args:
        return 0
    acc = check_number(args[0], "+")
    for x in args[1:]:
        acc = add2(acc, x)
    return acc


@builtin("*")
def times(*args: Any) -> Any:
    if not args:
        return 1
    acc = check_number(args[0], "*")
    for x in args[1:]:
        acc = mul2(acc, x)
    return acc


@builtin("-")
def minus(first: Any, *rest: Any) -> Any:
    if not rest:
        return sub2(0, first) if type(first) is not SingleFloat and type(first) is not float else type(first)(-first)
    acc = first
    for x in rest:
        acc = sub2(acc, x)
    return acc


@builtin("/")
def divide(first: Any, *rest: Any) -> Any:
    if not rest:
        return div2(1, first)
    acc = first
    for x in rest:
        acc = div2(acc, x)
    return acc


@builtin("1+")
def one_plus(x: Any) -> Any:
    return add2(x, 1)


@builtin("1-")
def one_minus(x: Any) -> Any:
    return sub2(x, 1)


def _cmp2(op: Callable[[Any, Any], bool], who: str) -> Callable[[Any, Any], bool]:
    def compare(a: Any, b: Any) -> bool:
        check_number(a, who)
        check_number(b, who)
        return op(a, b)

    return compare


lt2 = _cmp2(operator.lt, "<")
gt2 = _cmp2(operator.gt, ">")
le2 = _cmp2(operator.le, "<=")
ge2 = _cmp2(operator.ge, ">=")
num_eq2 = _cmp2(operator.eq, "=")


def _reuse(name: str) -> None:
    fn = _WHITELIST[name]

    def compare(*args: Any) -> Any:
        if not args:
            raise LispRuntimeError(f"{name}: expected at least one argument")
        try:
            return fn(*args)
        except Exception as e:  # the whitelist's ShopEvalError for a non-number
            raise LispRuntimeError(str(e)) from None

    builtin(name)(compare)


for _name in ("<", ">", "<=", ">=", "=", "/=", "MAX", "MIN"):
    _reuse(_name)


@builtin("ABS")
def lisp_abs(x: Any) -> Any:
    check_number(x, "abs")
    return type(x)(abs(x)) if type(x) is SingleFloat else abs(x)


@builtin("FLOAT")
def lisp_float(x: Any, proto: Any = None) -> Any:
    check_number(x, "float")
    if proto is not None:
        check_number(proto, "float")
    return _lisp_float(x, proto)


# -- division with remainder ---------------------------------------------------------

def _format_of(a: Any, b: Any) -> type | None:
    if type(a) is float or type(b) is float:
        return float
    if type(a) is SingleFloat or type(b) is SingleFloat:
        return SingleFloat
    return None


def _round_half_even(q: Any) -> int:
    return int(round(q))


def _quotient(who: str, rounding: Callable[[Any], int]) -> Callable[..., tuple[Any, Any]]:
    def values(x: Any, d: Any = 1) -> tuple[Any, Any]:
        check_number(x, who)
        check_number(d, who)
        if d == 0:
            raise LispRuntimeError(f"{who}: division by zero", condition_type="DIVISION-BY-ZERO")
        fmt = _format_of(x, d)
        if fmt is None:
            q = rounding(Fraction(x) / Fraction(d))
            return q, _norm(x - q * d)
        fx, fd = fmt(float(x)), fmt(float(d))
        q = rounding(_finite(fmt(fx / fd), who))
        rem = fmt(fx - fmt(fmt(float(q)) * fd))
        return q, rem

    return values


def _register_quotient(name: str, rounding: Callable[[Any], int]) -> None:
    mv = _quotient(name.lower(), rounding)

    def primary(x: Any, d: Any = 1) -> Any:
        return mv(x, d)[0]

    builtin(name, mv=mv)(primary)

    fmv = _quotient("f" + name.lower(), rounding)

    def float_mv(x: Any, d: Any = 1) -> tuple[Any, Any]:
        q, r = fmv(x, d)
        fmt = _format_of(x, d) or SingleFloat
        return fmt(float(q)), r

    def float_primary(x: Any, d: Any = 1) -> Any:
        return float_mv(x, d)[0]

    builtin("F" + name, mv=float_mv)(float_primary)


_register_quotient("FLOOR", math.floor)
_register_quotient("CEILING", math.ceil)
_register_quotient("TRUNCATE", math.trunc)
_register_quotient("ROUND", _round_half_even)

_floor_mv = _quotient("mod", math.floor)
_trunc_mv = _quotient("rem", math.trunc)


@builtin("MOD")
def lisp_mod(x: Any, d: Any) -> Any:
    return _floor_mv(x, d)[1]


@builtin("REM")
def lisp_rem(x: Any, d: Any) -> Any:
    return _trunc_mv(x, d)[1]


# -- powers, roots, transcendental functions -----------------------------------------

def _intexp(base: Any, power: int) -> Any:
    """BASE to the integer POWER by repeated squaring, in BASE's format."""
    if power < 0:
        return div2(1, _intexp(base, -power))
    if type(base) is int:
        if base not in (0, 1, -1) and base.bit_length() * power > MAX_INTEGER_BITS:
            raise LispMemoryLimit(f"expt: the power would have more than {MAX_INTEGER_BITS} bits")
        return base ** power
    if type(base) is Fraction:
        return _norm(base ** power)
    nextn = power >> 1
    total: Any = base if power & 1 else 1
    while nextn:
        base = mul2(base, base)
        if nextn & 1:
            total = mul2(base, total)
        nextn >>= 1
    return total if type(total) is not int else type(base)(float(total))


@builtin("EXPT")
def expt(base: Any, power: Any) -> Any:
    check_number(base, "expt")
    check_number(power, "expt")
    if type(power) is int:
        return _intexp(base, power)
    fmt = _format_of(base, power) or SingleFloat
    b, p = float(base), float(power)
    if b < 0 and not p.is_integer():
        raise LispRuntimeError("expt: a negative base to a fractional power is complex, which is not supported")
    if b == 0 and p < 0:
        raise LispRuntimeError("expt: division by zero")
    try:
        return fmt(_finite(math.pow(fmt(b), fmt(p)), "expt"))
    except OverflowError:
        raise LispRuntimeError("expt: floating-point overflow") from None


def _unary_float(name: str, fn: Callable[[float], float], domain: Callable[[float], bool] | None = None) -> None:
    def apply(x: Any) -> Any:
        check_number(x, name.lower())
        fmt = float if type(x) is float else SingleFloat
        v = float(fmt(float(x)))
        if domain is not None and not domain(v):
            raise LispRuntimeError(f"{name.lower()}: {number_name(x)} is outside the real domain "
                                   "(complex results are not supported)")
        try:
            return fmt(_finite(fn(v), name.lower()))
        except (OverflowError, ValueError):
            raise LispRuntimeError(f"{name.lower()}: floating-point overflow or invalid operation") from None

    builtin(name)(apply)


_unary_float("SQRT", math.sqrt, lambda v: v >= 0)
_unary_float("EXP", math.exp)
_unary_float("SIN", math.sin)
_unary_float("COS", math.cos)
_unary_float("TAN", math.tan)
_unary_float("ASIN", math.asin, lambda v: -1 <= v <= 1)
_unary_float("ACOS", math.acos, lambda v: -1 <= v <= 1)


@builtin("ATAN")
def atan(y: Any, x: Any = None) -> Any:
    check_number(y, "atan")
    if x is None:
        fmt: type = float if type(y) is float else SingleFloat
        return fmt(math.atan(float(fmt(float(y)))))
    check_number(x, "atan")
    fmt = _format_of(y, x) or SingleFloat
    return fmt(math.atan2(float(fmt(float(y))), float(fmt(float(x)))))


@builtin("LOG")
def log(x: Any, base: Any = None) -> Any:
    check_number(x, "log")
    if base is None:
        fmt: type = float if type(x) is float else SingleFloat
        v = float(fmt(float(x)))
        if v <= 0:
            raise LispRuntimeError(f"log: {number_name(x)} has no real logarithm (complex results are not supported)")
        return fmt(math.log(v))
    return div2(log(x), log(base))


@builtin("ISQRT")
def isqrt(n: Any) -> int:
    if type(n) is not int or n < 0:
        raise _type_error("isqrt", "a non-negative integer", n)
    return math.isqrt(n)


@builtin("SIGNUM")
def signum(x: Any) -> Any:
    check_number(x, "signum")
    s = (x > 0) - (x < 0)
    return type(x)(float(s)) if type(x) in _FLOATS else s


@builtin("GCD")
def gcd(*args: Any) -> int:
    return math.gcd(*(check_integer(a, "gcd") for a in args)) if args else 0


@builtin("LCM")
def lcm(*args: Any) -> int:
    return math.lcm(*(check_integer(a, "lcm") for a in args)) if args else 1


@builtin("NUMERATOR")
def numerator(x: Any) -> int:
    if type(x) is int:
        return x
    if type(x) is Fraction:
        return x.numerator
    raise _type_error("numerator", "a rational", x)


@builtin("DENOMINATOR")
def denominator(x: Any) -> int:
    if type(x) is int:
        return 1
    if type(x) is Fraction:
        return x.denominator
    raise _type_error("denominator", "a rational", x)


@builtin("RATIONAL")
def rational(x: Any) -> Any:
    check_number(x, "rational")
    return _norm(Fraction(x)) if type(x) in _FLOATS else x


@builtin("ASH")
def ash(n: Any, count: Any) -> int:
    i = check_integer(n, "ash")
    c = check_integer(count, "ash")
    if c > 0 and i and i.bit_length() + c > MAX_INTEGER_BITS:
        raise LispMemoryLimit(f"ash: the result would have more than {MAX_INTEGER_BITS} bits")
    return i << c if c >= 0 else i >> -c


def _bitwise(name: str, op: Callable[[int, int], int], unit: int) -> None:
    def apply(*args: Any) -> int:
        acc = unit
        for a in args:
            acc = op(acc, check_integer(a, name.lower()))
        return acc

    builtin(name)(apply)


_bitwise("LOGAND", operator.and_, -1)
_bitwise("LOGIOR", operator.or_, 0)
_bitwise("LOGXOR", operator.xor, 0)


@builtin("LOGNOT")
def lognot(n: Any) -> int:
    return ~check_integer(n, "lognot")


@builtin("LOGBITP")
def logbitp(index: Any, n: Any) -> Any:
    return T if (check_integer(n, "logbitp") >> check_integer(index, "logbitp")) & 1 else NIL


@builtin("INTEGER-LENGTH")
def integer_length(n: Any) -> int:
    m = check_integer(n, "integer-length")
    return (m if m >= 0 else ~m).bit_length()


# -- predicates ------------------------------------------------------------------------

def _pred(name: str, test: Callable[[Any], bool], what: str | None = None) -> None:
    def apply(x: Any) -> Any:
        if what == "number":
            check_number(x, name.lower())
        elif what == "integer":
            check_integer(x, name.lower())
        return T if test(x) else NIL

    builtin(name)(apply)


_pred("ZEROP", lambda x: x == 0, "number")
_pred("PLUSP", lambda x: x > 0, "number")
_pred("MINUSP", lambda x: x < 0, "number")
_pred("EVENP", lambda x: x % 2 == 0, "integer")
_pred("ODDP", lambda x: x % 2 == 1, "integer")
_pred("NUMBERP", lambda x: type(x) in (int, Fraction, SingleFloat, float))
_pred("REALP", lambda x: type(x) in (int, Fraction, SingleFloat, float))
_pred("INTEGERP", lambda x: type(x) is int)
_pred("RATIONALP", lambda x: type(x) is int or type(x) is Fraction)
_pred("FLOATP", lambda x: type(x) in _FLOATS)
_pred("COMPLEXP", lambda x: False)
